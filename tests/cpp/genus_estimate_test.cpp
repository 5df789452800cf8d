// The data's genus, estimated from a voxel shell of the samples (topology="auto" caps the
// fill-up's handles with it).
#include "clouds.h"
#include "genus_estimate.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace scanquad {
namespace {

// #n area-uniform samples of the torus (radii R, r) about `centre`, axis z.
std::vector<Vec3> torus_samples(int64_t n, const Vec3& centre = Vec3::Zero(), double R = 1.0, double r = 0.35,
                                uint64_t seed = 21) {
    test::Rng rng(seed);
    std::vector<Vec3> p;
    while (int64_t(p.size()) < n) {
        const double u = rng.uniform(0, 2 * M_PI), v = rng.uniform(0, 2 * M_PI);
        if (rng.uniform() >= (R + r * std::cos(v)) / (R + r)) continue;
        p.emplace_back(centre + Vec3((R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u), r * std::sin(v)));
    }
    return p;
}

bool inside_torus(const Vec3& q, const Vec3& centre, double R = 1.0, double r = 0.35) {
    const Vec3 d = q - centre;
    const double rho = std::hypot(d.x(), d.y());
    return (rho - R) * (rho - R) + d.z() * d.z() < r * r;
}

// Median distance to the 8th neighbour, by brute force (small clouds only).
double spacing_of(const std::vector<Vec3>& p) {
    std::vector<double> d8;
    for (size_t i = 0; i < p.size(); i += 7) {
        std::vector<double> d;
        for (const Vec3& q : p) d.push_back((q - p[i]).norm());
        std::nth_element(d.begin(), d.begin() + 8, d.end());
        d8.push_back(d[8]);
    }
    std::nth_element(d8.begin(), d8.begin() + std::ptrdiff_t(d8.size() / 2), d8.end());
    return d8[d8.size() / 2];
}

GenusEstimate estimate(const std::vector<Vec3>& p) { return estimate_genus(test::to_float(p), spacing_of(p)); }

TEST(GenusEstimate, SphereIsGenusZero) {
    const GenusEstimate g = estimate(test::sphere(8000));
    EXPECT_EQ(g.genus, 0);
    EXPECT_EQ(g.b0, 1);
    EXPECT_EQ(g.b2, 1);     // one cavity
    EXPECT_EQ(g.euler, 1);  // the filled solid: a ball
}

TEST(GenusEstimate, CubeSurfaceIsGenusZero) { EXPECT_EQ(estimate(test::cube_surface(8000)).genus, 0); }

TEST(GenusEstimate, TorusIsGenusOne) {
    const GenusEstimate g = estimate(torus_samples(12000));
    EXPECT_EQ(g.genus, 1);
    EXPECT_EQ(g.b1, 1);     // the filled solid: a solid torus
    EXPECT_EQ(g.euler, 0);
}

TEST(GenusEstimate, ThinPartsThatSplitTheInsideKeepTheGenus) {
    // A torus whose tube narrows to a thin wall at two places (as an ear or a tusk does): there
    // the shell fills the tube, so the inside is two cavities, and the genus is still 1.
    test::Rng rng(24);
    std::vector<Vec3> p;
    const double R = 1.0;
    const auto radius = [](double u) { return 0.012 + 0.338 * std::pow(std::abs(std::sin(u)), 0.5); };
    while (p.size() < 16000) {
        const double u = rng.uniform(0, 2 * M_PI), v = rng.uniform(0, 2 * M_PI), r = radius(u);
        if (rng.uniform() >= r * (R + r * std::cos(v)) / (0.35 * (R + 0.35))) continue;  // about area-uniform
        p.emplace_back((R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u), r * std::sin(v));
    }
    const GenusEstimate g = estimate(p);
    EXPECT_EQ(g.genus, 1);
    EXPECT_EQ(g.b0, 1);
    EXPECT_EQ(g.b2, 2);
}

TEST(GenusEstimate, SparseTorusIsGenusOne) {
    // 3,000 samples, the tube about 6 spacings across: the closing's thicker shell fills the tube
    // in whole, and the one-voxel shell decides (it finds the filled solid's one tunnel).
    test::Rng rng(3);
    std::vector<Vec3> p;
    for (int i = 0; i < 3000; ++i) {
        const double u = rng.uniform(0, 2 * M_PI), v = rng.uniform(0, 2 * M_PI), r = 1.0 + 0.35 * std::cos(v);
        p.emplace_back(r * std::cos(u), r * std::sin(u), 0.35 * std::sin(v));
    }
    EXPECT_EQ(estimate(p).genus, 1);
}

TEST(GenusEstimate, DoubleTorusIsGenusTwo) {
    const Vec3 a(-0.85, 0, 0), b(0.85, 0, 0);
    std::vector<Vec3> p;
    for (const Vec3& q : torus_samples(12000, a, 1.0, 0.35, 22))
        if (!inside_torus(q, b)) p.push_back(q);
    for (const Vec3& q : torus_samples(12000, b, 1.0, 0.35, 23))
        if (!inside_torus(q, a)) p.push_back(q);
    EXPECT_EQ(estimate(p).genus, 2);
}

TEST(GenusEstimate, TwoSpheresAreTwoShellsOfGenusZero) {
    std::vector<Vec3> p = test::sphere(5000, 1.0, Vec3(-3, 0, 0), 1);
    const std::vector<Vec3> q = test::sphere(5000, 1.0, Vec3(3, 0, 0), 2);
    p.insert(p.end(), q.begin(), q.end());
    const GenusEstimate g = estimate(p);
    EXPECT_EQ(g.genus, 0);
    EXPECT_EQ(g.b0, 2);
    EXPECT_EQ(g.b2, 2);
}

TEST(GenusEstimate, OpenSurfaceIsUnknown) {
    // A hemisphere (a scan seen from one side): no closed shell at any scale.
    std::vector<Vec3> p;
    for (const Vec3& q : test::sphere(8000))
        if (q.z() > 0.0) p.push_back(q);
    const GenusEstimate g = estimate(p);
    EXPECT_EQ(g.genus, -1);
    EXPECT_EQ(g.b2, 0);
}

TEST(GenusEstimate, LargeCloudsStayWithinTheVoxelBudget) {
    GenusEstimateOptions o;
    o.max_points = 2000;  // an even stride of the 8000 samples
    o.max_cells = 40;
    const std::vector<Vec3> p = test::sphere(8000);
    const GenusEstimate g = estimate_genus(test::to_float(p), spacing_of(p), o);
    EXPECT_EQ(g.genus, 0);
    EXPECT_GE(g.voxel, 2.0 / 36.0);
}

TEST(GenusEstimate, DegenerateInputIsUnknown) {
    EXPECT_EQ(estimate_genus({}, 0.1).genus, -1);
    EXPECT_EQ(estimate_genus(test::to_float(test::sphere(100)), 0.0).genus, -1);
}

TEST(GenusEstimate, Deterministic) {
    const std::vector<Vec3> p = torus_samples(6000);
    const GenusEstimate a = estimate(p), b = estimate(p);
    EXPECT_EQ(a.genus, b.genus);
    EXPECT_EQ(a.euler, b.euler);
    EXPECT_EQ(a.voxel, b.voxel);
}

}  // namespace
}  // namespace scanquad
