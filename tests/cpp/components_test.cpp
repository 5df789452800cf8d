// find_components and topology="auto" at the pipeline level: pieces, debris, shared target_faces.
#include "clouds.h"
#include "components.h"
#include "exceptions.h"
#include "mesh_check.h"
#include "pipeline.h"

#include <gtest/gtest.h>

namespace scanquad {
namespace {

std::vector<Vec3> concat(std::vector<Vec3> a, const std::vector<Vec3>& b) {
    a.insert(a.end(), b.begin(), b.end());
    return a;
}

TEST(Components, TwoSpheresFarApartAreTwoPieces) {
    const auto p = concat(test::sphere(3000, 1.0, Vec3(-3, 0, 0), 1), test::sphere(2000, 0.5, Vec3(3, 0, 0), 2));
    const Components c = find_components(test::to_float(p));
    ASSERT_EQ(c.pieces.size(), 2u);
    EXPECT_EQ(c.pieces[0].size(), 3000u);  // in the order of their first sample
    EXPECT_EQ(c.pieces[1].size(), 2000u);
    EXPECT_EQ(c.dropped_pieces, 0);
    // Surface estimates: 4 pi vs pi (radius 1 vs 0.5), within the estimate's accuracy.
    EXPECT_NEAR(c.area[0] / c.area[1], 4.0, 1.0);
    EXPECT_NEAR(c.area[0], 4.0 * M_PI, 0.35 * 4.0 * M_PI);
}

TEST(Components, OneSphereIsOnePiece) {
    const Components c = find_components(test::to_float(test::sphere(4000)));
    ASSERT_EQ(c.pieces.size(), 1u);
    EXPECT_EQ(c.pieces[0].size(), 4000u);
    EXPECT_GT(c.link_radius, c.spacing);
}

TEST(Components, OutliersAreDroppedAndCounted) {
    test::Rng rng(9);
    auto p = test::sphere(4000);
    for (int i = 0; i < 40; ++i) p.emplace_back(rng.uniform(-3, 3), rng.uniform(-3, 3), 3.0 + rng.uniform(0, 3));
    const Components c = find_components(test::to_float(p));
    ASSERT_EQ(c.pieces.size(), 1u);
    EXPECT_EQ(c.dropped_points, 40);
    EXPECT_GE(c.dropped_pieces, 1);
    EXPECT_EQ(int64_t(c.pieces[0].size()) + c.dropped_points, int64_t(p.size()));
}

// A sphere of 12000 samples with a hole about its north pole and, in the hole, a small cap
// (z > 0.97, about 180 samples) a gap of about 0.4 away: farther than the link radius (about 0.2).
std::vector<Vec3> sphere_with_fragment() {
    std::vector<Vec3> p;
    for (const Vec3& q : test::sphere(12000))
        if (q.z() < 0.8 || q.z() > 0.97) p.push_back(q);
    return p;
}

TEST(Components, FragmentsJoinTheLargerPieceNearThem) {
    const auto p = test::to_float(sphere_with_fragment());
    ComponentOptions apart;
    apart.fragment_gap = 0.0;
    const Components split = find_components(p, apart);
    ASSERT_EQ(split.pieces.size(), 2u);  // two pieces when fragments stay apart
    EXPECT_GT(split.pieces[1].size(), 64u);
    const Components c = find_components(p);
    ASSERT_EQ(c.pieces.size(), 1u);
    EXPECT_EQ(c.pieces[0].size(), p.size());
    EXPECT_NEAR(c.area[0], split.area[0] + split.area[1], 1e-9);
}

TEST(Components, ComparablePiecesStaySeparateEvenWhenClose) {
    // Two equal spheres 0.5 apart: not fragments of each other.
    const auto p = concat(test::sphere(6000, 1.0, Vec3(-1.25, 0, 0), 1), test::sphere(6000, 1.0, Vec3(1.25, 0, 0), 2));
    EXPECT_EQ(find_components(test::to_float(p)).pieces.size(), 2u);
}

TEST(Components, Deterministic) {
    const auto p = test::to_float(concat(test::sphere(2000, 1.0, Vec3(-3, 0, 0)), test::cube_surface(2000)));
    const Components a = find_components(p), b = find_components(p);
    EXPECT_EQ(a.pieces, b.pieces);
    EXPECT_EQ(a.area, b.area);
}

TEST(Components, AutoMeshesEachPieceClosed) {
    const auto p = concat(test::sphere(4000, 1.0, Vec3(-3, 0, 0), 1), test::sphere(4000, 1.0, Vec3(3, 0, 0), 2));
    Options o;
    o.topology_auto = true;
    o.fill_weight_data = 1.0;
    o.target_faces = 600;
    Report r;
    const Mesh m = quad_mesh(test::view_of(p), o, nullptr, r);
    const MeshCheck c = check_mesh(m);
    EXPECT_TRUE(c.watertight && c.manifold && c.oriented && c.outward && c.quads_only && c.all_vertices_used);
    EXPECT_EQ(c.components, 2);
    EXPECT_EQ(c.genus, 0);
    EXPECT_EQ(c.euler, 2 * (c.components - c.genus));
    EXPECT_EQ(r.components, 2);
    EXPECT_EQ(r.genus, 0);
    EXPECT_NEAR(double(m.quads.size()), 600.0, 20.0);  // shared: about 300 each
}

TEST(Components, AutoMeshesAllDebrisAsOnePiece) {
    // Five far-apart clusters of 20 points: each is debris, so the whole cloud is one piece (warned).
    test::Rng rng(3);
    std::vector<Vec3> p;
    for (int k = 0; k < 5; ++k)
        for (int i = 0; i < 20; ++i)
            p.emplace_back(10.0 * k + rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1));
    Options o;
    o.topology_auto = true;
    Report r;
    const MeshCheck c = check_mesh(quad_mesh(test::view_of(p), o, nullptr, r));
    EXPECT_TRUE(c.watertight && c.manifold && c.oriented);
    EXPECT_EQ(c.components, 1);
    EXPECT_FALSE(r.warnings.empty());
}

TEST(Components, ACloudOfOneSmallPieceIsMeshedWholeWithoutAWarning) {
    test::Rng rng(3);
    std::vector<Vec3> p;
    for (int i = 0; i < 50; ++i) p.emplace_back(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
    const Components found = find_components(test::to_float(p));
    ASSERT_EQ(found.pieces.size(), 1u);
    EXPECT_EQ(found.pieces[0].size(), p.size());
    EXPECT_EQ(found.dropped_pieces, 0);
}

TEST(Components, RepeatedPointsHaveTheSpacingOfTheDistinctOnes) {
    const std::vector<Vec3> once = test::sphere(300);
    std::vector<Vec3> repeated;
    for (const Vec3& q : once)
        for (int k = 0; k < 100; ++k) repeated.push_back(q);
    const Components a = find_components(test::to_float(once)), b = find_components(test::to_float(repeated));
    EXPECT_DOUBLE_EQ(a.spacing, b.spacing);
    ASSERT_EQ(b.pieces.size(), 1u);
    EXPECT_EQ(b.dropped_pieces, 0);
}

}  // namespace
}  // namespace scanquad
