// Prints what carrying colours costs next to the raw pipeline (the paper's defaults, leaf_size 100),
// for clouds of 100k, 1.4M and 10M points (or the sizes given as arguments): the best of five runs
// (wall time) of the pipeline and of transfer_colors (colors.h, uint8 RGB colours that are a
// function of position) on one and on two threads, the colours' share of the pipeline's time, and
// the transfer's own figures. The best, not the median: on a shared machine the other jobs only
// ever add time. Checks that both thread counts give the same colours.
// Usage: scanquad_colors_benchmark [points ...]
#include "bench_cloud.h"
#include "colors.h"
#include "pipeline.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double best(const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); }

}  // namespace

int main(int argc, char** argv) {
    std::vector<int64_t> sizes{100000, 1400000, 10000000};
    if (argc > 1) {
        sizes.clear();
        for (int i = 1; i < argc; ++i) sizes.push_back(std::atoll(argv[i]));
    }
    constexpr int kRuns = 5;
    std::printf("| points | vertices | pipeline s (1 thread) | colours s (1 thread) | colours / pipeline | "
                "pipeline s (2 threads) | colours s (2 threads) | colours / pipeline | vertices from neighbours | "
                "thin vertices |\n");
    std::printf("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for (const int64_t n : sizes) {
        const std::vector<double> xyz = scanquad::bench::make_cloud(n);
        std::vector<uint8_t> rgb(size_t(3 * n));
        for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = uint8_t(std::lround(127.5 + 127.0 * std::sin(3.0 * xyz[i])));
        const scanquad::PointsView view{xyz.data(), n, 24, 8, false};
        scanquad::ColorsView colors;
        colors.data = rgb.data();
        colors.count = n;
        colors.row_stride = 3;
        colors.col_stride = 1;
        double pipeline[2], transfer[2];
        std::vector<float> out[2];
        scanquad::ColorTransferStats stats;
        scanquad::Mesh mesh;
        for (int t = 0; t < 2; ++t) {
            scanquad::Options options;  // the paper's defaults: the raw preset
            options.threads = t + 1;
            scanquad::ColorTransferOptions co;
            co.threads = t + 1;
            std::vector<double> p, c;
            for (int run = 0; run < kRuns; ++run) {
                scanquad::Report report;
                auto t0 = std::chrono::steady_clock::now();
                mesh = scanquad::quad_mesh(view, options, nullptr, report);
                p.push_back(seconds_since(t0));
                t0 = std::chrono::steady_clock::now();
                out[t] = scanquad::transfer_colors(view, colors, mesh, co, stats);
                c.push_back(seconds_since(t0));
            }
            pipeline[t] = best(p);
            transfer[t] = best(c);
        }
        std::printf("| %lld | %zu | %.3f | %.4f | %.1f%% | %.3f | %.4f | %.1f%% | %lld | %lld |\n", (long long)n,
                    mesh.vertices.size(), pipeline[0], transfer[0], 100.0 * transfer[0] / pipeline[0], pipeline[1],
                    transfer[1], 100.0 * transfer[1] / pipeline[1], (long long)stats.from_neighbors,
                    (long long)stats.thin_vertices);
        if (out[0] != out[1]) {
            std::printf("ERROR: the two-thread colours differ from the one-thread colours\n");
            return 1;
        }
        std::fflush(stdout);
    }
    return 0;
}
