// The fill-up's data term and bridges (handles): guarantees hold, genus follows the merges.
#include "clouds.h"
#include "exceptions.h"
#include "fillup.h"
#include "mesh_check.h"
#include "pipeline.h"

#include <gtest/gtest.h>

namespace scanquad {
namespace {

// #n samples of the torus (radii R, r), area-uniform.
std::vector<Vec3> torus_cloud(int64_t n, double R = 1.0, double r = 0.35, uint64_t seed = 11) {
    test::Rng rng(seed);
    std::vector<Vec3> p;
    while (int64_t(p.size()) < n) {
        const double u = rng.uniform(0, 2 * M_PI), v = rng.uniform(0, 2 * M_PI);
        if (rng.uniform() >= (R + r * std::cos(v)) / (R + r)) continue;
        p.emplace_back((R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u), r * std::sin(v));
    }
    return p;
}

MeshCheck mesh_with(const std::vector<Vec3>& p, bool bridges, double data_weight, int64_t faces, Report& r) {
    Options o;
    o.fill_bridges = bridges;
    o.fill_weight_data = data_weight;
    o.target_faces = faces;
    const Mesh m = quad_mesh(test::view_of(p), o, nullptr, r);
    return check_mesh(m);
}

void expect_closed(const MeshCheck& c) {
    EXPECT_TRUE(c.quads_only && c.all_vertices_used && c.finite);
    EXPECT_TRUE(c.watertight && c.manifold && c.oriented && c.outward);
    ASSERT_GE(c.genus, 0);
    EXPECT_EQ(c.euler, 2 * (c.components - c.genus));
}

TEST(Bridges, TorusGetsOneHandle) {
    Report r;
    const MeshCheck c = mesh_with(torus_cloud(20000), true, 1.0, 2000, r);
    expect_closed(c);
    EXPECT_EQ(c.genus, 1);
    EXPECT_EQ(r.bridges_merged, 1);
    EXPECT_GE(r.bridges_split, 1);
    EXPECT_EQ(r.genus, c.genus);
}

TEST(Bridges, SphereStaysGenusZero) {
    for (int64_t faces : {300, 1000, 3000}) {
        Report r;
        const MeshCheck c = mesh_with(test::sphere(20000), true, 1.0, faces, r);
        expect_closed(c);
        EXPECT_EQ(c.genus, 0) << faces;
        EXPECT_EQ(r.bridges_merged, 0) << faces;
    }
}

TEST(Bridges, GenusIsTheNumberOfMerges) {
    for (uint64_t seed : {11u, 12u, 13u}) {
        Report r;
        const MeshCheck c = mesh_with(torus_cloud(12000, 1.0, 0.35, seed), true, 1.0, 1200, r);
        expect_closed(c);
        EXPECT_EQ(c.genus, r.bridges_merged);
    }
}

TEST(Bridges, MergesStopAtTheCap) {
    const auto p = torus_cloud(20000);
    Options o;
    o.fill_bridges = true;
    o.fill_weight_data = 1.0;
    o.target_faces = 2000;
    o.fill_max_merges = 0;
    Report r;
    const MeshCheck c = check_mesh(quad_mesh(test::view_of(p), o, nullptr, r));
    expect_closed(c);
    EXPECT_EQ(c.genus, 0);
    EXPECT_EQ(r.bridges_merged, 0);
    o.fill_max_merges = 1;
    Report r1;
    const MeshCheck c1 = check_mesh(quad_mesh(test::view_of(p), o, nullptr, r1));
    expect_closed(c1);
    EXPECT_EQ(c1.genus, 1);
    EXPECT_EQ(r1.bridges_merged, 1);
}

TEST(Bridges, AutoFindsTheTorusHandleAndNoneOnTheSphere) {
    for (int64_t faces : {500, 1500}) {
        Options o;
        o.topology_auto = true;
        o.fill_weight_data = 1.0;
        o.target_faces = faces;
        Report rt, rs;
        const MeshCheck t = check_mesh(quad_mesh(test::view_of(torus_cloud(20000)), o, nullptr, rt));
        expect_closed(t);
        EXPECT_EQ(t.genus, 1) << faces;
        const MeshCheck s = check_mesh(quad_mesh(test::view_of(test::sphere(20000)), o, nullptr, rs));
        expect_closed(s);
        EXPECT_EQ(s.genus, 0) << faces;
        EXPECT_EQ(rs.bridges_merged, 0) << faces;
    }
}

TEST(Bridges, AutoGivesNoHandleWhenTheGenusIsUnknown) {
    // A torus scanned from above only: its samples do not close up, so no handle is trusted.
    std::vector<Vec3> p;
    for (const Vec3& q : torus_cloud(20000))
        if (q.z() > -0.2) p.push_back(q);
    Options o;
    o.topology_auto = true;
    o.fill_weight_data = 1.0;
    o.target_faces = 1000;
    Report r;
    const MeshCheck c = check_mesh(quad_mesh(test::view_of(p), o, nullptr, r));
    expect_closed(c);
    EXPECT_EQ(c.genus, 0);
    EXPECT_EQ(r.bridges_merged, 0);
    // Without the cap the genus still follows the merges.
    Options any = o;
    any.topology_auto = false;
    any.fill_bridges = true;
    Report ra;
    const MeshCheck ca = check_mesh(quad_mesh(test::view_of(p), any, nullptr, ra));
    expect_closed(ca);
    EXPECT_EQ(ca.genus, ra.bridges_merged);
}

TEST(Bridges, DataTermAloneKeepsGenusZero) {
    Report r;
    const MeshCheck c = mesh_with(torus_cloud(12000), false, 1.0, 1000, r);
    expect_closed(c);
    EXPECT_EQ(c.genus, 0);
    EXPECT_EQ(r.bridges_split + r.bridges_merged, 0);
}

TEST(Bridges, OffByDefaultIsThePaper) {
    const auto p = torus_cloud(8000);
    Report a, b;
    Options o;
    o.target_faces = 500;
    const Mesh ma = quad_mesh(test::view_of(p), o, nullptr, a);
    o.fill_weight_data = 0.0;
    o.fill_bridges = false;
    o.topology_auto = false;
    const Mesh mb = quad_mesh(test::view_of(p), o, nullptr, b);
    EXPECT_EQ(ma.quads, mb.quads);
    EXPECT_EQ(check_mesh(ma).genus, 0);
}

TEST(Bridges, NeedSamples) {
    Mesh m = test::grid(2, 2);
    BoundaryLoop loop;
    FillUpOptions o;
    o.bridges = true;
    EXPECT_THROW(fill_up(m, {loop}, o), InvalidInput);
}

TEST(Bridges, Deterministic) {
    const auto p = torus_cloud(12000);
    Report a, b;
    Options o;
    o.fill_bridges = true;
    o.fill_weight_data = 1.0;
    o.target_faces = 1200;
    const Mesh ma = quad_mesh(test::view_of(p), o, nullptr, a);
    const Mesh mb = quad_mesh(test::view_of(p), o, nullptr, b);
    EXPECT_EQ(ma.quads, mb.quads);
    EXPECT_EQ(ma.vertices, mb.vertices);
}

}  // namespace
}  // namespace scanquad
