#pragma once
// Work shared among threads, the caller's included, with the first exception re-thrown in the
// caller (the native code never lets one escape a thread).
#include <atomic>
#include <exception>
#include <functional>
#include <mutex>
#include <system_error>
#include <thread>
#include <vector>

namespace scanquad {

//! Runs `work(caller)` on the calling thread (caller = true) and on each of up to `threads - 1`
//! new threads, and joins them before returning. `work` takes its share itself (blocks from an
//! atomic counter, say) and should return early once `stop` is set, which happens when any call
//! throws; the first exception is re-thrown here. `wait`, if given, runs on the caller after its
//! own share, while the others finish (progress reports). Threads the system refuses are not
//! started: the others do the work.
inline void run_on_threads(int threads, std::atomic<bool>& stop, const std::function<void(bool)>& work,
                           const std::function<void()>& wait = {}) {
    std::vector<std::thread> pool;
    std::mutex mutex;
    std::exception_ptr error;
    try {
        for (int w = 1; w < threads; ++w)
            pool.emplace_back([&] {
                try {
                    work(false);
                } catch (...) {
                    std::lock_guard<std::mutex> lock(mutex);
                    if (!error) error = std::current_exception();
                    stop = true;
                }
            });
    } catch (const std::system_error&) {
    }
    try {
        work(true);
        if (wait) wait();
    } catch (...) {
        stop = true;
        for (auto& t : pool) t.join();
        throw;
    }
    for (auto& t : pool) t.join();
    if (error) std::rethrow_exception(error);
}

}  // namespace scanquad
