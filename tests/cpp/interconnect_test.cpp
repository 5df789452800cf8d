// Section 4.1: hierarchical interconnection of the tiles into one oriented disk.
#include "interconnect.h"

#include "clouds.h"
#include "leaf_fit.h"
#include "mesh_check.h"
#include "tiles.h"

#include <gtest/gtest.h>

#include <map>
#include <set>
#include <string>

using namespace scanquad;
using namespace scanquad::test;

namespace {

struct Stages {
    KdTree tree;
    std::vector<Vec3> vertices;
    InterconnectResult joined;
};

Stages run_until_interconnect(const std::vector<Vec3>& cloud, int64_t tiles, int rectify = 0,
                              const InterconnectOptions& options = {}) {
    Stages s;
    std::vector<Vec3f> pts = to_float(cloud);
    s.tree = build_kdtree(pts, tiles);
    LeafFitStats stats;
    s.vertices = fit_leaves(pts, s.tree, stats);
    std::vector<Quad> q = build_tiles(s.tree, s.vertices);
    rectify_tiles(s.vertices, q, rectify);
    s.joined = interconnect(s.tree, s.vertices, std::move(q), options);
    return s;
}

void expect_one_oriented_disk(const Stages& s, int64_t tiles) {
    const auto& quads = s.joined.quads;
    const auto& loop = s.joined.loops[0];
    const int64_t nv = int64_t(s.vertices.size());
    ASSERT_EQ(nv, 4 * tiles);
    ASSERT_EQ(int64_t(quads.size()), 2 * tiles - 1);
    ASSERT_EQ(int64_t(loop.size()), nv) << "the loop's length equals the vertex count";

    // Every vertex exactly once on the loop.
    std::vector<int> seen(size_t(nv), 0);
    for (const BoundaryEdge& e : loop) {
        ASSERT_GE(e.from, 0);
        ASSERT_LT(e.from, nv);
        ++seen[size_t(e.from)];
    }
    for (int64_t v = 0; v < nv; ++v) EXPECT_EQ(seen[size_t(v)], 1) << "vertex " << v;

    // Directed edges: each interior edge once in each direction, none twice the same way.
    std::map<std::pair<int32_t, int32_t>, int32_t> directed;  // -> face
    for (size_t f = 0; f < quads.size(); ++f)
        for (int k = 0; k < 4; ++k) {
            const auto key = std::make_pair(quads[f][size_t(k)], quads[f][size_t((k + 1) % 4)]);
            EXPECT_EQ(directed.count(key), 0u) << "directed edge used twice: consistent orientation broken";
            directed[key] = int32_t(f);
        }
    std::set<std::pair<int32_t, int32_t>> open;
    for (const auto& [e, f] : directed)
        if (!directed.count({e.second, e.first})) open.insert(e);
    EXPECT_EQ(int64_t(open.size()), nv) << "open half-edges";

    // The loop is exactly the open half-edges, in their faces' orientation, chained.
    for (size_t k = 0; k < loop.size(); ++k) {
        const int32_t a = loop[k].from, b = loop[(k + 1) % loop.size()].from;
        const auto it = directed.find({a, b});
        ASSERT_NE(it, directed.end()) << "loop edge " << a << "->" << b << " is not a face's half-edge";
        EXPECT_EQ(it->second, loop[k].face) << "loop edge " << a << "->" << b << " names the wrong face";
        EXPECT_TRUE(open.count({a, b})) << "loop edge " << a << "->" << b << " is interior";
    }

    // A disk: one component, manifold, V - E + F = 1.
    Mesh m{s.vertices, quads};
    const MeshCheck c = check_mesh(m);
    EXPECT_TRUE(c.quads_only);
    EXPECT_TRUE(c.all_vertices_used);
    EXPECT_EQ(c.boundary_edges, nv);
    EXPECT_EQ(c.nonmanifold_edges, 0);
    EXPECT_EQ(c.misoriented_edges, 0);
    EXPECT_EQ(c.nonmanifold_vertices, 0);
    EXPECT_EQ(c.components, 1);
    EXPECT_EQ(c.euler, 1);
    EXPECT_GT(s.joined.mean_edge_length, 0.0);
    EXPECT_GE(s.joined.relaxed, 0);
}

}  // namespace

TEST(Interconnect, EdgeNormalPointsAwayFromItsQuad) {
    const Vec3 a(0, 0, 0), b(1, 0, 0), c(1, 1, 0), d(0, 1, 0);
    const Vec3 centroid = 0.25 * (a + b + c + d);
    const Vec3 n = (c - a).cross(d - b);
    const std::array<Vec3, 4> p{a, b, c, d};
    const std::array<Vec3, 4> expect{Vec3(0, -1, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(-1, 0, 0)};
    for (int k = 0; k < 4; ++k) {
        for (double sign : {1.0, -1.0}) {  // tile normals are unsigned
            for (bool reverse : {false, true}) {
                const Vec3& from = reverse ? p[size_t((k + 1) % 4)] : p[size_t(k)];
                const Vec3& to = reverse ? p[size_t(k)] : p[size_t((k + 1) % 4)];
                const Vec3 e = edge_normal(from, to, centroid, sign * n);
                EXPECT_LE((e - expect[size_t(k)]).norm(), 1e-12) << k;
            }
        }
    }
    // A non-planar, skewed quad: unit length, perpendicular to the edge and to the face normal,
    // pointing away from the centroid.
    Rng rng(5);
    for (int trial = 0; trial < 200; ++trial) {
        std::array<Vec3, 4> q;
        for (int k = 0; k < 4; ++k) {
            const double ang = M_PI / 2 * k + rng.uniform(-0.4, 0.4);
            q[size_t(k)] = Vec3(std::cos(ang), std::sin(ang), 0.3 * rng.normal()) * rng.uniform(0.5, 2);
        }
        const Vec3 g = 0.25 * (q[0] + q[1] + q[2] + q[3]);
        const Vec3 fn = (q[2] - q[0]).cross(q[3] - q[1]);
        for (int k = 0; k < 4; ++k) {
            const Vec3& x = q[size_t(k)];
            const Vec3& y = q[size_t((k + 1) % 4)];
            const Vec3 e = edge_normal(x, y, g, fn);
            EXPECT_NEAR(e.norm(), 1.0, 1e-12);
            EXPECT_NEAR(e.dot((y - x).normalized()), 0.0, 1e-9);
            EXPECT_NEAR(e.dot(fn.normalized()), 0.0, 1e-9);
            EXPECT_GT(e.dot(0.5 * (x + y) - g), 0.0);
        }
    }
}

TEST(Interconnect, EdgeNormalOfDegenerateQuads) {
    // Zero face normal: still away from the centroid, perpendicular to the edge.
    const Vec3 e = edge_normal(Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.5, -2, 0), Vec3::Zero());
    EXPECT_LE((e - Vec3(0, 1, 0)).norm(), 1e-12);
    // Everything coincides: the zero vector, never NaN.
    const Vec3 z = edge_normal(Vec3(1, 1, 1), Vec3(1, 1, 1), Vec3(1, 1, 1), Vec3::Zero());
    EXPECT_TRUE(z.allFinite());
    EXPECT_EQ(z, Vec3::Zero());
}

TEST(Interconnect, LeavesOneOrientedDiskWithOneLoop) {
    struct Case {
        std::string name;
        std::vector<Vec3> cloud;
    };
    const std::vector<Case> cases = {
        {"sphere", sphere(4000)},
        {"ellipsoid", ellipsoid(4000, Vec3(4, 1, 0.5))},
        {"cube", cube_surface(4000)},
        {"flat", flat_square(3000)},
        {"lopsided", lopsided_sphere(4000)},
        {"noisy_sphere", noisy(sphere(4000), 0.01)},
    };
    for (const Case& c : cases)
        for (int64_t tiles : {2, 3, 4, 7, 16, 33, 128, 250}) {
            SCOPED_TRACE(testing::Message() << c.name << " tiles=" << tiles);
            const Stages s = run_until_interconnect(c.cloud, tiles);
            expect_one_oriented_disk(s, tiles);
        }
}

TEST(Interconnect, HoldsWithRectifiedTilesAndStrictOrLooseThresholds) {
    for (double lambda : {1.0, 4.0, 10.0})
        for (int rectify : {0, 3}) {
            InterconnectOptions o;
            o.lambda = lambda;
            SCOPED_TRACE(testing::Message() << "lambda=" << lambda << " rectify=" << rectify);
            const Stages s = run_until_interconnect(ellipsoid(3000, Vec3(1, 2, 3)), 64, rectify, o);
            expect_one_oriented_disk(s, 64);
        }
    // Tiny neighbour counts force the relaxation fallback, which must never fail.
    InterconnectOptions tight;
    tight.lambda = 0.01;
    tight.neighbors = 1;
    tight.max_pairs = 1;
    const Stages s = run_until_interconnect(cube_surface(3000), 100, 0, tight);
    expect_one_oriented_disk(s, 100);
}

TEST(Interconnect, DeterministicForTheSameInput) {
    const auto cloud = noisy(sphere(5000), 0.005);
    const Stages a = run_until_interconnect(cloud, 77);
    const Stages b = run_until_interconnect(cloud, 77);
    EXPECT_EQ(a.joined.quads, b.joined.quads);
    ASSERT_EQ(a.joined.loops[0].size(), b.joined.loops[0].size());
    for (size_t k = 0; k < a.joined.loops[0].size(); ++k) {
        EXPECT_EQ(a.joined.loops[0][k].from, b.joined.loops[0][k].from);
        EXPECT_EQ(a.joined.loops[0][k].face, b.joined.loops[0][k].face);
    }
}

TEST(Interconnect, LoneTilesAreLeftOutAndTheLoopsRenumbered) {
    // Three tiles: 0 and 2 joined by connector 3 into one piece, tile 1 joined to nothing.
    InterconnectResult joined;
    joined.quads = {{0, 1, 2, 3}, {4, 5, 6, 7}, {8, 9, 10, 11}, {1, 8, 11, 2}};
    joined.loops = {{{0, 0}, {1, 3}, {8, 2}, {9, 2}, {10, 2}, {11, 3}, {2, 0}, {3, 0}},
                    {{4, 1}, {5, 1}, {6, 1}, {7, 1}}};
    EXPECT_EQ(drop_lone_tiles(joined, 3), 1);
    const std::vector<Quad> kept{{0, 1, 2, 3}, {8, 9, 10, 11}, {1, 8, 11, 2}};
    EXPECT_EQ(joined.quads, kept);
    ASSERT_EQ(joined.loops.size(), 1u);
    const std::vector<int32_t> faces{0, 2, 1, 1, 1, 2, 0, 0};  // tile 2 is face 1 now, connector 3 face 2
    for (size_t k = 0; k < faces.size(); ++k) EXPECT_EQ(joined.loops[0][k].face, faces[k]) << k;
    // Lone tiles that are all there is are kept: nothing would close over them.
    InterconnectResult alone;
    alone.quads = {{0, 1, 2, 3}, {4, 5, 6, 7}};
    alone.loops = {{{0, 0}, {1, 0}, {2, 0}, {3, 0}}, {{4, 1}, {5, 1}, {6, 1}, {7, 1}}};
    EXPECT_EQ(drop_lone_tiles(alone, 2), 0);
    EXPECT_EQ(alone.quads.size(), 2u);
    EXPECT_EQ(alone.loops.size(), 2u);
}
