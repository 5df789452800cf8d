// Prints the seconds scanquad::count_self_intersections takes on about 200k faces: a quad sphere
// (no intersection), the same sphere crumpled by noise (many), its triangles, and the paper's
// mesh (default options) of a bumpy ellipsoid cloud. Each figure is the best of three runs: the
// process's CPU seconds (what one core spends, whatever else the machine runs) and wall seconds.
// Usage: scanquad_bench_self_intersection [faces]   (default 200000)
#include "pipeline.h"
#include "bench_cloud.h"
#include "self_intersection.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <functional>
#include <random>
#include <string>
#include <vector>

namespace {

using scanquad::Mesh;
using scanquad::Quad;
using scanquad::Vec3;

// 6 n^2 quads of the cube [-1, 1]^3's sides, welded, moved onto the unit sphere.
Mesh quad_sphere(int n) {
    Mesh m;
    std::vector<int32_t> id(size_t(n + 1) * size_t(n + 1) * size_t(n + 1), -1);
    auto vertex = [&](int x, int y, int z) {
        int32_t& i = id[(size_t(z) * size_t(n + 1) + size_t(y)) * size_t(n + 1) + size_t(x)];
        if (i < 0) {
            i = int32_t(m.vertices.size());
            m.vertices.push_back((Vec3(x, y, z) * (2.0 / n) - Vec3::Ones()).normalized());
        }
        return i;
    };
    const int di[4] = {0, 1, 1, 0}, dj[4] = {0, 0, 1, 1};
    for (int a = 0; a < 3; ++a)
        for (int side : {0, n})
            for (int i = 0; i < n; ++i)
                for (int j = 0; j < n; ++j) {
                    Quad q;
                    for (int k = 0; k < 4; ++k) {
                        int c[3];
                        c[a] = side, c[(a + 1) % 3] = i + di[k], c[(a + 2) % 3] = j + dj[k];
                        q[size_t(k)] = vertex(c[0], c[1], c[2]);
                    }
                    if (side == 0) std::swap(q[1], q[3]);
                    m.quads.push_back(q);
                }
    return m;
}

struct Seconds {
    double wall = 1e300, cpu = 1e300;  //!< the best of three runs; cpu: of the whole process
};

double cpu_now() {
    timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

Seconds best_of_three(const std::function<void()>& run) {
    Seconds best;
    for (int i = 0; i < 3; ++i) {
        const auto t0 = std::chrono::steady_clock::now();
        const double c0 = cpu_now();
        run();
        best.cpu = std::min(best.cpu, cpu_now() - c0);
        best.wall = std::min(best.wall, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    return best;
}

template <class Face>
void row(const char* name, const std::vector<Vec3>& v, const std::vector<Face>& faces) {
    const int64_t nv = int64_t(v.size()), nf = int64_t(faces.size());
    scanquad::SelfIntersectionOptions one, two;
    two.threads = 2;
    int64_t count1 = 0, count2 = 0;
    const Seconds index = best_of_three([&] { scanquad::FaceIntersectionIndex built(v.data(), nv, faces.data(), nf); });
    const Seconds total1 = best_of_three([&] { count1 = scanquad::count_self_intersections(v.data(), nv, faces.data(), nf, one).count; });
    const Seconds total2 = best_of_three([&] { count2 = scanquad::count_self_intersections(v.data(), nv, faces.data(), nf, two).count; });
    std::printf("| %s | %lld | %.3f | %.3f | %.3f | %.3f | %lld |\n", name, (long long)nf, index.cpu, total1.cpu, total1.wall,
                total2.wall, (long long)count1);
    if (count1 != count2) std::printf("ERROR: %lld pairs on one thread, %lld on two\n", (long long)count1, (long long)count2);
    std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
    const int64_t faces = argc > 1 ? std::max<int64_t>(6, std::atoll(argv[1])) : 200000;
    const int n = std::max(1, int(std::lround(std::sqrt(double(faces) / 6.0))));
    std::printf("| mesh | faces | index CPU s | total CPU s (1 thread) | total s (1 thread) | total s (2 threads) | "
                "self-intersections |\n");
    std::printf("|---|---|---|---|---|---|---|\n");

    const Mesh sphere = quad_sphere(n);
    row("quad sphere", sphere.vertices, sphere.quads);

    Mesh crumpled = sphere;
    std::mt19937_64 rng(7);
    std::normal_distribution<double> gauss(0.0, 1.0);
    const double edge = M_PI / 2 / n;
    for (Vec3& p : crumpled.vertices) p += 0.3 * edge * Vec3(gauss(rng), gauss(rng), gauss(rng));
    row("quad sphere, noise 0.3 edge", crumpled.vertices, crumpled.quads);

    std::vector<scanquad::Triangle> tris;
    for (const Quad& q : sphere.quads) tris.push_back({q[0], q[1], q[2]}), tris.push_back({q[0], q[2], q[3]});
    row("its triangles", sphere.vertices, tris);

    const std::vector<double> xyz = scanquad::bench::make_cloud(5 * faces);
    scanquad::Options options;  // the paper's method
    options.target_faces = faces;
    scanquad::Report report;
    const Mesh mesh = scanquad::quad_mesh(scanquad::PointsView{xyz.data(), int64_t(xyz.size() / 3), 24, 8, false}, options,
                                          nullptr, report);
    const std::string name = "raw mesh of a bumpy ellipsoid (" + std::to_string(xyz.size() / 3) + " points)";
    row(name.c_str(), mesh.vertices, mesh.quads);
    return 0;
}
