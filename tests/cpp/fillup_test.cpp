// Section 4.2: the fill-up objective (equations 5-7) and the closing of open loops.
#include "fillup.h"

#include "clouds.h"
#include "expect_mesh.h"
#include "leaf_fit.h"
#include "mesh_check.h"
#include "tiles.h"

#include <gtest/gtest.h>

#include <map>

using namespace scanquad;
using namespace scanquad::test;

namespace {

// The open loops of a consistently oriented quad mesh with boundary, as fill_up expects them.
std::vector<BoundaryLoop> open_loops(const Mesh& m) {
    std::map<std::pair<int32_t, int32_t>, int32_t> directed;
    for (size_t f = 0; f < m.quads.size(); ++f)
        for (int k = 0; k < 4; ++k) directed[{m.quads[f][size_t(k)], m.quads[f][size_t((k + 1) % 4)]}] = int32_t(f);
    std::map<int32_t, std::pair<int32_t, int32_t>> next;  // from -> (to, face)
    for (const auto& [e, f] : directed)
        if (!directed.count({e.second, e.first})) next[e.first] = {e.second, f};
    std::vector<BoundaryLoop> loops;
    while (!next.empty()) {
        BoundaryLoop loop;
        int32_t v = next.begin()->first;
        while (next.count(v)) {
            const auto [to, f] = next[v];
            loop.push_back({v, f});
            next.erase(v);
            v = to;
        }
        loops.push_back(loop);
    }
    return loops;
}

// An open cylinder of n by h quads (two boundary loops of n edges).
Mesh tube(int n, int h) {
    Mesh t;
    for (int j = 0; j <= h; ++j)
        for (int i = 0; i < n; ++i)
            t.vertices.emplace_back(std::cos(2 * M_PI * i / n), std::sin(2 * M_PI * i / n), double(j));
    auto id = [&](int i, int j) { return int32_t(j * n + (i + n) % n); };
    for (int j = 0; j < h; ++j)
        for (int i = 0; i < n; ++i) t.quads.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)});
    return t;
}

void expect_closed_genus0(const Mesh& m, int64_t components = 1) {
    expect_closed(m, 0, components, /*outward=*/false);
}

}  // namespace

TEST(FillUpObjective, SquareIsPerfect) {
    // p0 -> p1 -> p2 -> p3 along the open edges; the new edge closes p3 -> p0.
    const Vec3 p0(0, 0, 0), p1(0, 1, 0), p2(1, 1, 0), p3(1, 0, 0);
    EXPECT_DOUBLE_EQ(fillup_phi(p0, p1, p2, p3), 0.0);
    EXPECT_DOUBLE_EQ(fillup_theta(p0, p1, p2, p3), 0.0);
    EXPECT_DOUBLE_EQ(fillup_objective(p0, p1, p2, p3, FillUpOptions{}), 0.0);
    // Scale and position do not matter.
    const Vec3 o(5, -7, 3);
    EXPECT_NEAR(fillup_phi(o + 9 * p0, o + 9 * p1, o + 9 * p2, o + 9 * p3), 0.0, 1e-15);
    EXPECT_NEAR(fillup_theta(o + 9 * p0, o + 9 * p1, o + 9 * p2, o + 9 * p3), 0.0, 1e-15);
}

TEST(FillUpObjective, OppositeSidesAreTheWorstAngle) {
    // eL = p1 - p0 points up, eR = p2 - p3 points down.
    const Vec3 p0(0, 0, 0), p1(0, 1, 0), p3(1, 0, 0), p2(1, -1, 0);
    EXPECT_DOUBLE_EQ(fillup_theta(p0, p1, p2, p3), 1.0);
    // Perpendicular sides: one half.
    EXPECT_NEAR(fillup_theta(Vec3(0, 0, 0), Vec3(0, 1, 0), Vec3(2, 0, 0), Vec3(1, 0, 0)), 0.5, 1e-15);
    // 60 degrees: (cos 60 - 1) / -2 = 1/4.
    const Vec3 e60(std::cos(M_PI / 3), std::sin(M_PI / 3), 0);
    EXPECT_NEAR(fillup_theta(Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(3, 0, 0) + e60, Vec3(3, 0, 0)), 0.25, 1e-15);
}

TEST(FillUpObjective, EdgeLengthRatio) {
    // A 2 by 1 rectangle, new edge the long side: 4 |2/6 - 1/4| = 1/3; the short side: 4 |1/6 - 1/4| = 1/3.
    EXPECT_NEAR(fillup_phi(Vec3(0, 0, 0), Vec3(0, 1, 0), Vec3(2, 1, 0), Vec3(2, 0, 0)), 1.0 / 3.0, 1e-15);
    EXPECT_NEAR(fillup_phi(Vec3(0, 0, 0), Vec3(2, 0, 0), Vec3(2, 1, 0), Vec3(0, 1, 0)), 1.0 / 3.0, 1e-15);
    // New edge as long as the three others together (a flat quad, no area): 4 |1/2 - 1/4| = 1.
    EXPECT_NEAR(fillup_phi(Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(2, 0, 0), Vec3(3, 0, 0)), 1.0, 1e-15);
    // New edge of zero length (p3 == p0): 4 |0 - 1/4| = 1.
    EXPECT_NEAR(fillup_phi(Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(1, 1, 0), Vec3(0, 0, 0)), 1.0, 1e-15);
    // A 3 by 4 rectangle: sides 3 (eL), 4 (eC), 3 (eR), new edge 4: 4 |4/14 - 1/4| = 1/7.
    EXPECT_NEAR(fillup_phi(Vec3(0, 0, 0), Vec3(0, 3, 0), Vec3(4, 3, 0), Vec3(4, 0, 0)), 1.0 / 7.0, 1e-15);
}

TEST(FillUpObjective, DegenerateTriples) {
    const Vec3 p(1, 2, 3);
    EXPECT_DOUBLE_EQ(fillup_phi(p, p, p, p), 1.0);   // zero perimeter: the worst
    EXPECT_DOUBLE_EQ(fillup_theta(p, p, p, p), 1.0); // zero-length sides: the worst
    EXPECT_DOUBLE_EQ(fillup_theta(p, p, Vec3(2, 2, 3), Vec3(3, 2, 3)), 1.0);  // eL zero
    EXPECT_DOUBLE_EQ(fillup_theta(Vec3(0, 0, 0), Vec3(0, 1, 0), p, p), 1.0);  // eR zero
    // Always in [0, 1].
    Rng rng(8);
    for (int i = 0; i < 1000; ++i) {
        const Vec3 a(rng.normal(), rng.normal(), rng.normal()), b(rng.normal(), rng.normal(), rng.normal()),
            c(rng.normal(), rng.normal(), rng.normal()), d(rng.normal(), rng.normal(), rng.normal());
        const double phi = fillup_phi(a, b, c, d), theta = fillup_theta(a, b, c, d);
        EXPECT_GE(phi, 0.0);
        EXPECT_LE(phi, 1.0 + 1e-12) << "the new edge is never longer than the other three together";
        EXPECT_GE(theta, -1e-15);
        EXPECT_LE(theta, 1.0 + 1e-15);
    }
}

TEST(FillUpObjective, WeightedSum) {
    const Vec3 p0(0, 0, 0), p1(0, 1, 0), p2(2, 0, 0), p3(1, 0, 0);
    const double phi = fillup_phi(p0, p1, p2, p3), theta = fillup_theta(p0, p1, p2, p3);
    for (double w : {0.0, 0.25, 0.5, 1.0}) {
        FillUpOptions o;
        o.weight_phi = w;
        o.weight_theta = 1 - w;
        EXPECT_NEAR(fillup_objective(p0, p1, p2, p3, o), w * phi + (1 - w) * theta, 1e-15);
    }
}

TEST(FillUp, ClosesTheFourEdgeLoopOfAnOpenBox) {
    Mesh m = cube();
    m.quads.pop_back();  // a box without its last face
    const auto loops = open_loops(m);
    ASSERT_EQ(loops.size(), 1u);
    ASSERT_EQ(loops[0].size(), 4u);
    const FillUpStats st = fill_up(m, loops, FillUpOptions{});
    EXPECT_EQ(st.quads_added, 1);
    EXPECT_EQ(st.split_vertices, 0);
    EXPECT_EQ(m.quads.size(), 6u);
    expect_closed_genus0(m);
}

TEST(FillUp, ClosesGridDisks) {
    for (auto [nx, ny] : {std::pair{1, 1}, {2, 1}, {3, 1}, {2, 2}, {4, 3}, {7, 5}, {10, 10}}) {
        Mesh m = grid(nx, ny);
        // Lift the inner vertices a little so the disk is curved.
        for (Vec3& p : m.vertices) p.z() = 0.1 * std::sin(p.x()) * std::sin(p.y());
        const size_t f0 = m.quads.size(), v0 = m.vertices.size();
        const auto loops = open_loops(m);
        ASSERT_EQ(loops.size(), 1u);
        SCOPED_TRACE(testing::Message() << nx << " by " << ny);
        const FillUpStats st = fill_up(m, loops, FillUpOptions{});
        EXPECT_EQ(int64_t(m.quads.size() - f0), st.quads_added);
        EXPECT_EQ(int64_t(m.vertices.size() - v0), st.split_vertices);
        expect_closed_genus0(m);
        EXPECT_EQ(m.quads.size() + 2, m.vertices.size());
    }
}

TEST(FillUp, ClosesSeveralLoopsAtOnce) {
    for (int n : {4, 6, 8, 12}) {
        Mesh m = tube(n, 3);
        const auto loops = open_loops(m);
        ASSERT_EQ(loops.size(), 2u);
        SCOPED_TRACE(n);
        fill_up(m, loops, FillUpOptions{});
        expect_closed_genus0(m);
    }
    // Two separate disks: two components.
    Mesh a = grid(3, 2), b = grid(2, 2);
    for (Vec3& p : b.vertices) p += Vec3(10, 0, 0);
    Mesh m = merged(a, b);
    const auto loops = open_loops(m);
    ASSERT_EQ(loops.size(), 2u);
    fill_up(m, loops, FillUpOptions{});
    expect_closed_genus0(m, 2);
}

TEST(FillUp, ClosesTheInterconnectionOutput) {
    for (int64_t tiles : {2, 3, 8, 21, 64, 200}) {
        for (const auto& cloud : {sphere(3000), cube_surface(3000), flat_square(3000), lopsided_sphere(3000)}) {
            std::vector<Vec3f> pts = to_float(cloud);
            const KdTree tree = build_kdtree(pts, tiles);
            LeafFitStats fs;
            Mesh m;
            m.vertices = fit_leaves(pts, tree, fs);
            InterconnectResult j = interconnect(tree, m.vertices, build_tiles(tree, m.vertices), InterconnectOptions{});
            m.quads = j.quads;
            SCOPED_TRACE(testing::Message() << "tiles=" << tiles);
            const FillUpStats st = fill_up(m, j.loops, FillUpOptions{});
            expect_closed_genus0(m);
            EXPECT_EQ(m.quads.size() + 2, m.vertices.size());
            EXPECT_EQ(st.quads_added, int64_t(m.quads.size() - j.quads.size()));
            if (st.split_vertices == 0) { EXPECT_EQ(int64_t(m.quads.size()), 4 * tiles - 2); }
        }
    }
}

TEST(FillUp, WeightsOnlyChangeTheShapeNotTheGuarantees) {
    std::vector<Vec3f> pts = to_float(ellipsoid(4000, Vec3(3, 1, 1)));
    const KdTree tree = build_kdtree(pts, 50);
    LeafFitStats fs;
    const std::vector<Vec3> v = fit_leaves(pts, tree, fs);
    const InterconnectResult j = interconnect(tree, v, build_tiles(tree, v), InterconnectOptions{});
    for (double w : {0.0, 0.3, 1.0}) {
        Mesh m{v, j.quads};
        FillUpOptions o;
        o.weight_phi = w;
        o.weight_theta = 1 - w;
        fill_up(m, j.loops, o);
        SCOPED_TRACE(w);
        expect_closed_genus0(m);
    }
}

TEST(FillUp, DegenerateLoopsFallBackAndStayValid) {
    // All vertices of a disk coincide: every objective is the worst, yet the mesh closes.
    Mesh m = grid(3, 2);
    for (Vec3& p : m.vertices) p = Vec3(1, 1, 1);
    fill_up(m, open_loops(m), FillUpOptions{});
    const MeshCheck c = check_mesh(m);
    EXPECT_TRUE(c.watertight);
    EXPECT_TRUE(c.oriented);
    EXPECT_TRUE(c.manifold);
    EXPECT_EQ(c.genus, 0);
    // No loops: nothing to do.
    Mesh closed = cube();
    const FillUpStats st = fill_up(closed, {}, FillUpOptions{});
    EXPECT_EQ(st.quads_added, 0);
    EXPECT_EQ(closed.quads.size(), 6u);
}

TEST(FillUp, BridgeGridTakesAnyGap) {
    // The bridges' cell grid with cells far smaller than the coordinates (a cast that overflowed)
    // or far wider than the mesh: its cell indices are clamped, and the tube still closes.
    for (double gap : {1e-310, 1e-3, 1e300}) {
        Mesh m = tube(8, 3);
        std::vector<Vec3f> samples;
        for (const Vec3& p : m.vertices) samples.push_back(p.cast<float>());
        FillUpOptions o;
        o.samples = &samples;
        o.bridges = true;
        o.bridge_max_gap = gap;
        SCOPED_TRACE(gap);
        const FillUpStats st = fill_up(m, open_loops(m), o);
        expect_closed(m, st.bridges_merged, 1, /*outward=*/false);
    }
}
