// Corner repair: the vertices of quads with a reflex or near-degenerate corner move along the scan
// until the quads around them are well shaped; the count of bad quads never grows, the topology
// never changes, a clean mesh is left alone, the result is deterministic.
#include "corners.h"

#include "exceptions.h"
#include "opt_helpers.h"
#include "untangle.h"

#include <gtest/gtest.h>

#include <random>

using namespace scanquad;
using namespace scanquad::test;

namespace {

// Outward normals of the cube [0,1]^3 at each face's centre: the references the pipeline would get
// from the samples' orientation.
std::vector<Vec3> cube_references(const Mesh& m) {
    std::vector<Vec3> out;
    for (const Quad& q : m.quads) {
        Vec3 c = Vec3::Zero();
        for (int32_t v : q) c += m.vertices[size_t(v)];
        c = c / 4.0 - Vec3::Constant(0.5);
        Eigen::Index axis = 0;
        c.cwiseAbs().maxCoeff(&axis);
        Vec3 n = Vec3::Zero();
        n[axis] = c[axis] > 0 ? 1.0 : -1.0;
        out.push_back(n);
    }
    return out;
}

int64_t folded_quads(const Mesh& m) {
    const std::vector<Vec3> ref = cube_references(m);
    int64_t n = 0;
    for (size_t f = 0; f < m.quads.size(); ++f) n += is_folded(m.vertices, m.quads[f], ref[f]);
    return n;
}

// The interior vertices of the cube's top side (z = 1, away from its edges).
std::vector<size_t> top_interior(const Mesh& m) {
    std::vector<size_t> out;
    for (size_t i = 0; i < m.vertices.size(); ++i) {
        const Vec3& p = m.vertices[i];
        if (std::abs(p.z() - 1.0) < 1e-9 && p.x() > 0.2 && p.x() < 0.8 && p.y() > 0.2 && p.y() < 0.8) out.push_back(i);
    }
    return out;
}

}  // namespace

TEST(CornerRepair, MendsAVertexPushedAcrossItsNeighbour) {
    Mesh m = grid_cube(3);  // 8 by 8 quads a side, spacing 1/8
    const std::vector<size_t> top = top_interior(m);
    ASSERT_FALSE(top.empty());
    const size_t v = top[top.size() / 2];
    m.vertices[v] += Vec3(0.11, 0.11, 0.0);  // past the diagonal of the quad it points into
    ASSERT_GT(bad_quads(m), 0);
    const Mesh before = m;
    const std::vector<Vec3f> samples = cube_samples(20000);
    const SampleSurface surface(samples);
    const CornerRepairStats s = repair_corners(m, surface, cube_references(m));
    EXPECT_EQ(s.bad_before, bad_quads(before));
    EXPECT_EQ(s.bad_after, 0);
    EXPECT_EQ(bad_quads(m), 0);
    EXPECT_GT(s.moves, 0);
    EXPECT_EQ(m.quads, before.quads);
    EXPECT_NEAR(m.vertices[v].z(), 1.0, 1e-6);  // it stays on the scan
    // Only vertices of the quads around the damage moved.
    for (size_t i = 0; i < m.vertices.size(); ++i)
        if ((before.vertices[i] - before.vertices[v]).norm() > 0.4) {
            EXPECT_EQ(m.vertices[i], before.vertices[i]) << i;
        }
}

TEST(CornerRepair, MendsOnlyTheBadQuadsFlaggedWhenAsked) {
    // Two vertices pushed across their neighbours, on the top and on the bottom side.
    Mesh m = grid_cube(3);
    const std::vector<size_t> top = top_interior(m);
    ASSERT_FALSE(top.empty());
    const size_t v = top[top.size() / 2];
    size_t w = 0;
    for (size_t i = 0; i < m.vertices.size(); ++i)
        if ((m.vertices[i] - Vec3(m.vertices[v].x(), m.vertices[v].y(), 0.0)).norm() < 1e-9) w = i;
    ASSERT_NE(w, v);
    m.vertices[v] += Vec3(0.11, 0.11, 0.0);
    m.vertices[w] += Vec3(0.11, 0.11, 0.0);
    const Mesh before = m;
    const int64_t bad = bad_quads(m);
    // Only the quads at the top vertex flagged.
    std::vector<uint8_t> only(m.quads.size(), 0);
    for (size_t f = 0; f < m.quads.size(); ++f)
        for (int32_t u : m.quads[f]) only[f] = only[f] || size_t(u) == v;
    const std::vector<Vec3f> samples = cube_samples(20000);
    const SampleSurface surface(samples);
    CornerRepairOptions o;
    o.only = &only;
    const CornerRepairStats s = repair_corners(m, surface, cube_references(m), o);
    EXPECT_EQ(s.bad_before, bad);          // counted over the whole mesh
    EXPECT_EQ(s.bad_after, bad_quads(m));
    EXPECT_GT(s.bad_after, 0);
    EXPECT_LT(s.bad_after, bad);
    EXPECT_EQ(m.vertices[w], before.vertices[w]);  // the bottom was not visited
    for (size_t f = 0; f < m.quads.size(); ++f)
        if (only[f]) {
            EXPECT_GE(min_corner_sine(m.vertices, m.quads[f]), kBadCornerSine) << f;
        }
    // A flag per face, or nothing.
    only.pop_back();
    EXPECT_THROW(repair_corners(m, surface, cube_references(m), o), InvalidInput);
}

TEST(CornerRepair, NeverAddsBadQuadsAndIsDeterministic) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> jitter(-0.06, 0.06);  // under half the spacing: nothing folds
    const std::vector<Vec3f> samples = cube_samples(20000);
    const SampleSurface surface(samples);
    int64_t damaged = 0;
    for (int trial = 0; trial < 10; ++trial) {
        Mesh m = grid_cube(3);
        for (size_t i : top_interior(m)) m.vertices[i] += Vec3(jitter(rng), jitter(rng), 0.0);
        const int64_t before = bad_quads(m), folded = folded_quads(m);
        Mesh again = m;
        const CornerRepairStats s = repair_corners(m, surface, cube_references(m));
        repair_corners(again, surface, cube_references(again));
        EXPECT_EQ(m.vertices, again.vertices);
        EXPECT_EQ(s.bad_before, before);
        EXPECT_LE(s.bad_after, s.bad_before);
        EXPECT_EQ(s.bad_after, bad_quads(m));
        EXPECT_EQ(m.quads, grid_cube(3).quads);
        // No more quads turned over against the surface than before.
        EXPECT_LE(folded_quads(m), folded);
        damaged += s.bad_before;
        EXPECT_EQ(s.bad_after, 0) << trial;  // a flat side leaves every quad room to be mended
    }
    EXPECT_GE(damaged, 15);
}

TEST(CornerRepair, LeavesACleanMeshAlone) {
    Mesh m = grid_cube(3);
    const Mesh before = m;
    const std::vector<Vec3f> samples = cube_samples(5000);
    const SampleSurface surface(samples);
    const CornerRepairStats s = repair_corners(m, surface, cube_references(m));
    EXPECT_EQ(s.bad_before, 0);
    EXPECT_EQ(s.moves, 0);
    EXPECT_EQ(s.passes, 0);
    EXPECT_EQ(m.vertices, before.vertices);
}

TEST(CornerRepair, IsFoldedComparesWithTheReference) {
    const Mesh m = grid_cube(1);
    const std::vector<Vec3> ref = cube_references(m);
    for (size_t f = 0; f < m.quads.size(); ++f) {
        EXPECT_FALSE(is_folded(m.vertices, m.quads[f], ref[f]));
        EXPECT_TRUE(is_folded(m.vertices, m.quads[f], -ref[f]));
        EXPECT_FALSE(is_folded(m.vertices, m.quads[f], Vec3::Zero()));
    }
}

TEST(CornerRepair, RejectsWrongInput) {
    Mesh m = grid_cube(1);
    const std::vector<Vec3f> samples = cube_samples(2000);
    const SampleSurface surface(samples);
    EXPECT_THROW(repair_corners(m, surface, std::vector<Vec3>(3)), InvalidInput);
    CornerRepairOptions o;
    o.directions = 2;
    EXPECT_THROW(repair_corners(m, surface, cube_references(m), o), InvalidInput);
    o = {};
    o.max_move = 0.0;
    EXPECT_THROW(repair_corners(m, surface, cube_references(m), o), InvalidInput);
}

TEST(CornerRepair, ThePipelineReportsWhatItRepaired) {
    const std::vector<Vec3> cloud = sphere(6000, 1.0, Vec3::Zero(), 3);
    Options o;
    o.target_faces = 600;
    o.reduce_singularities = true;
    o.repair_corners = true;
    Report r;
    const Mesh m = run_pipeline(cloud, o, &r);
    expect_closed(m);
    EXPECT_LE(r.corners_bad_after, r.corners_bad_before);
    EXPECT_EQ(r.corners_bad_after, bad_quads(m));
    o.repair_corners = false;
    Report plain;
    const Mesh p = run_pipeline(cloud, o, &plain);
    EXPECT_EQ(p.quads, m.quads);  // only positions change
    EXPECT_EQ(plain.corners_bad_before, 0);
}

// Across a part thinner than the reach of a vertex's nearest samples the local fit is poor; the
// repair keeps each vertex in the box of those samples (in their principal frame), so it raises no
// spike off the part. A 1000:1:1 needle, measured: 1.04 radii off the axis at most before the
// repair, 1.51 after it, 3.41 when the box was not kept.
TEST(CornerRepair, RaisesNoSpikeOnANeedle) {
    const std::vector<Vec3> cloud = ellipsoid(3000, Vec3(1000, 1, 1), 5);
    Options o;
    o.target_faces = 1000;
    o.reduce_singularities = true;
    o.subdivision_levels = 1;
    o.smooth_iterations = 5;
    o.adaptive = o.regular_reduction = true;  // the quality preset's alignment
    Report plain;
    const Mesh before = run_pipeline(cloud, o, &plain);
    o.repair_corners = true;
    Report r;
    const Mesh m = run_pipeline(cloud, o, &r);
    expect_closed(m);
    EXPECT_LT(r.corners_bad_after, r.corners_bad_before);
    double off_before = 0.0, off = 0.0;
    for (const Vec3& v : before.vertices) off_before = std::max(off_before, std::hypot(v.y(), v.z()));
    for (const Vec3& v : m.vertices) off = std::max(off, std::hypot(v.y(), v.z()));
    EXPECT_LE(off, std::max(1.75, off_before)) << "before the repair " << off_before;
}
