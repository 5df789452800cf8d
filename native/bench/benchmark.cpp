// Prints, for clouds of 10k, 100k, 1.4M and 10M points (or the sizes given as arguments), the
// seconds of each stage on one thread, the peak memory of that run, the total on two threads (and
// checks that both meshes are identical), and in the same run the memory-bound floor: a bare
// single-thread median-split partition (std::nth_element recursion) of the same points down to
// the same leaf count. Usage: scanquad_benchmark [points ...]
#include "bench_cloud.h"
#include "kdtree.h"
#include "pipeline.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

namespace {

using scanquad::Vec3f;
using scanquad::bench::make_cloud;

void partition(std::vector<Vec3f>& p, int64_t b, int64_t e, int64_t leaves, int axis) {
    if (leaves <= 1) return;
    const int64_t m = b + (e - b) / 2;
    std::nth_element(p.begin() + b, p.begin() + m, p.begin() + e,
                     [axis](const Vec3f& u, const Vec3f& v) { return u[axis] < v[axis]; });
    partition(p, b, m, leaves / 2, (axis + 1) % 3);
    partition(p, m, e, leaves - leaves / 2, (axis + 1) % 3);
}

// The floor: copy the rows into a packed float32 buffer, then median-split it to `leaves`.
double floor_seconds(const std::vector<double>& xyz, int64_t leaves) {
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<Vec3f> p(xyz.size() / 3);
    for (size_t i = 0; i < p.size(); ++i) p[i] = Vec3f(float(xyz[3 * i]), float(xyz[3 * i + 1]), float(xyz[3 * i + 2]));
    partition(p, 0, int64_t(p.size()), leaves, 0);
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

long peak_kib() {
    std::ifstream status("/proc/self/status");
    std::string line;
    while (std::getline(status, line))
        if (line.rfind("VmHWM:", 0) == 0) return std::atol(line.c_str() + 6);
    return -1;
}

void reset_peak() { std::ofstream("/proc/self/clear_refs") << "5"; }

}  // namespace

int main(int argc, char** argv) {
    std::vector<int64_t> sizes{10000, 100000, 1400000, 10000000};
    if (argc > 1) {
        sizes.clear();
        for (int i = 1; i < argc; ++i) sizes.push_back(std::atoll(argv[i]));
    }
    std::printf("| points | leaves | faces | input s | kdtree s | leaf_fit s | tiles s | orient_tiles s | interconnect s | fillup s | "
                "total s (1 thread) | total s (2 threads) | floor s | 1 thread / floor | 2 threads / floor | "
                "peak MiB | input MiB | peak / input |\n");
    std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (const int64_t n : sizes) {
        const std::vector<double> xyz = make_cloud(n);
        scanquad::PointsView view{xyz.data(), n, 24, 8, false};
        scanquad::Options options;  // the paper's defaults: leaf_size 100
        options.threads = 1;
        scanquad::Report report;
        reset_peak();
        const scanquad::Mesh mesh = scanquad::quad_mesh(view, options, nullptr, report);
        const long peak = peak_kib();
        scanquad::Options two = options;
        two.threads = 2;
        scanquad::Report report2;
        const scanquad::Mesh mesh2 = scanquad::quad_mesh(view, two, nullptr, report2);
        const double floor = floor_seconds(xyz, report.leaves);
        auto sec = [](const scanquad::Report& r, const char* stage) {
            for (const auto& [name, s] : r.seconds)
                if (name == stage) return s;
            return 0.0;
        };
        const double input_mib = double(xyz.size() * sizeof(double)) / (1024.0 * 1024.0);
        std::printf("| %lld | %lld | %lld | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.2f | %.2f | "
                    "%.1f | %.1f | %.2f |\n",
                    (long long)n, (long long)report.leaves, (long long)mesh.quads.size(), sec(report, "input"),
                    sec(report, "kdtree"), sec(report, "leaf_fit"), sec(report, "tiles"), sec(report, "orient_tiles"),
                    sec(report, "interconnect"),
                    sec(report, "fillup"), sec(report, "total"), sec(report2, "total"), floor,
                    sec(report, "total") / floor, sec(report2, "total") / floor, double(peak) / 1024.0, input_mib,
                    double(peak) / 1024.0 / input_mib);
        if (mesh2.quads != mesh.quads || mesh2.vertices != mesh.vertices) {
            std::printf("ERROR: the two-thread mesh differs from the one-thread mesh\n");
            return 1;
        }
        std::fflush(stdout);
    }
    return 0;
}
