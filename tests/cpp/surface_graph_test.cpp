// On-surface adjacency (issue 23): the samples' graph, the tree's splits by piece and by weight,
// the leaf adjacency, the interconnection as a forest and the fill-up along the surface.
#include "surface_graph.h"

#include "clouds.h"
#include "exceptions.h"
#include "face_grid.h"
#include "fillup.h"
#include "interconnect.h"
#include "kdtree.h"
#include "leaf_fit.h"
#include "mesh_check.h"
#include "orientation.h"
#include "self_intersection.h"
#include "smoothing.h"
#include "tiles.h"
#include "union_find.h"

#include <gtest/gtest.h>

#include <set>

using namespace scanquad;
using namespace scanquad::test;

namespace {

// Two unit squares, z = 0 and z = gap, #n samples each: two sheets far closer than a leaf is
// wide, far farther apart than the samples are.
std::vector<Vec3> two_sheets(int64_t n, double gap, uint64_t seed = 11) {
    Rng rng(seed);
    std::vector<Vec3> p;
    for (int s = 0; s < 2; ++s)
        for (int64_t i = 0; i < n; ++i) p.emplace_back(rng.uniform(), rng.uniform(), s * gap);
    return p;
}

// Which sheet each point of `pts` lies on (z above half the gap).
int sheet_of(const Vec3f& p, double gap) { return p.z() > 0.5 * gap ? 1 : 0; }

bool symmetric(const SampleGraph& g) {
    for (size_t i = 0; i < g.size(); ++i)
        for (const int32_t* t = g.begin(i); t != g.end(i); ++t)
            if (!std::binary_search(g.begin(size_t(*t)), g.end(size_t(*t)), int32_t(i))) return false;
    return true;
}

}  // namespace

TEST(SampleGraph, IsSymmetricSortedAndTheSameForAnyThreadCount) {
    const std::vector<Vec3f> pts = to_float(sphere(5000));
    SampleGraphOptions one, two;
    one.threads = 1;
    two.threads = 2;
    const SampleGraph a = sample_graph(pts, one), b = sample_graph(pts, two);
    ASSERT_EQ(a.size(), pts.size());
    EXPECT_TRUE(symmetric(a));
    for (size_t i = 0; i < a.size(); ++i) {
        EXPECT_GE(a.end(i) - a.begin(i), one.neighbors) << "each point keeps its own k nearest";
        EXPECT_TRUE(std::is_sorted(a.begin(i), a.end(i)));
        EXPECT_TRUE(std::find(a.begin(i), a.end(i), int32_t(i)) == a.end(i)) << "no self-link";
    }
    EXPECT_EQ(a.offsets, b.offsets);
    EXPECT_EQ(a.targets, b.targets);
}

TEST(SampleGraph, LinksThePiecesTheNearestLeaveApart) {
    // Every point of a sphere repeated 20 times: the 8 nearest of each are its own copies.
    std::vector<Vec3f> pts;
    for (const Vec3& p : sphere(300))
        for (int c = 0; c < 20; ++c) pts.push_back(p.cast<float>());
    const auto pieces = [](const SampleGraph& g) {
        UnionFind<int32_t> uf(g.size());
        for (size_t i = 0; i < g.size(); ++i)
            for (const int32_t* t = g.begin(i); t != g.end(i); ++t) uf.unite(int32_t(i), *t);
        std::set<int32_t> roots;
        for (size_t i = 0; i < g.size(); ++i) roots.insert(uf.find(int32_t(i)));
        return roots.size();
    };
    SampleGraphOptions apart;
    apart.link_pieces = false;
    EXPECT_EQ(pieces(sample_graph(pts, apart)), 300u);
    const SampleGraph g = sample_graph(pts);
    EXPECT_EQ(pieces(g), 1u);
    EXPECT_TRUE(symmetric(g));
    // Two sheets far apart stay linked by a single pair of edges.
    const std::vector<Vec3f> sheets = to_float(two_sheets(1000, 0.5));
    const SampleGraph h = sample_graph(sheets);
    EXPECT_EQ(pieces(h), 1u);
    int64_t crossing = 0;
    for (size_t i = 0; i < h.size(); ++i)
        for (const int32_t* t = h.begin(i); t != h.end(i); ++t)
            crossing += sheet_of(sheets[i], 0.5) != sheet_of(sheets[size_t(*t)], 0.5);
    EXPECT_EQ(crossing, 2);
}

TEST(SampleGraph, RenumberFollowsTheOrder) {
    const std::vector<Vec3f> pts = to_float(sphere(500));
    const SampleGraph g = sample_graph(pts);
    std::vector<int32_t> order(pts.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = int32_t(order.size() - 1 - i);  // reversed
    const SampleGraph r = renumber(g, order);
    EXPECT_TRUE(symmetric(r));
    for (size_t p = 0; p < r.size(); ++p) {
        std::set<int32_t> expected;
        for (const int32_t* t = g.begin(size_t(order[p])); t != g.end(size_t(order[p])); ++t)
            expected.insert(int32_t(order.size() - 1) - *t);
        EXPECT_EQ(std::set<int32_t>(r.begin(p), r.end(p)), expected);
    }
}

TEST(SurfaceTree, SplitsTwoSheetsByPieceSoThatNoLeafStraddlesThem) {
    const double gap = 0.08;  // about 5 sample spacings; the leaves are 0.09 wide
    const std::vector<Vec3> cloud = two_sheets(4000, gap);
    // Without the graph, the planes split the sheets side by side: leaves hold samples of both.
    {
        std::vector<Vec3f> pts = to_float(cloud);
        const KdTree tree = build_kdtree(pts, 64);
        int straddling = 0;
        for (int32_t id : tree.leaves) {
            const KdNode& n = tree.nodes[size_t(id)];
            std::set<int> sheets;
            for (int64_t p = n.begin; p < n.end; ++p) sheets.insert(sheet_of(pts[size_t(p)], gap));
            straddling += sheets.size() > 1;
        }
        EXPECT_GT(straddling, 64) << "the test needs leaves wider than the gap";
    }
    std::vector<Vec3f> pts = to_float(cloud);
    SampleGraphOptions separate;  // the sheets as two separate surfaces: their pieces not linked
    separate.link_pieces = false;
    const SampleGraph graph = sample_graph(pts, separate);
    for (size_t i = 0; i < graph.size(); ++i)
        for (const int32_t* t = graph.begin(i); t != graph.end(i); ++t)
            ASSERT_EQ(sheet_of(pts[i], gap), sheet_of(pts[size_t(*t)], gap)) << "no link crosses the gap";
    KdTreeOptions o;
    o.graph = &graph;
    const KdTree tree = build_kdtree(pts, 64, o);
    ASSERT_EQ(tree.order.size(), pts.size());
    ASSERT_EQ(tree.leaf_samples.size(), tree.leaves.size());
    EXPECT_EQ(tree.nodes[0].axis, kPieceSplit) << "the root holds two pieces";
    for (size_t l = 0; l < tree.leaves.size(); ++l) {
        const KdNode& n = tree.nodes[size_t(tree.leaves[l])];
        // The leaf's vertex comes from its largest piece, which comes first in its range.
        ASSERT_GT(tree.leaf_samples[l], 0);
        ASSERT_LE(tree.leaf_samples[l], n.end - n.begin);
        std::set<int> sheets;
        for (int64_t p = n.begin; p < n.begin + tree.leaf_samples[l]; ++p) sheets.insert(sheet_of(pts[size_t(p)], gap));
        EXPECT_EQ(sheets.size(), 1u) << "leaf " << l;
    }
    // The points moved with their graph indices.
    const std::vector<Vec3f> original = to_float(cloud);
    for (size_t p = 0; p < pts.size(); ++p) EXPECT_EQ(pts[p], original[size_t(tree.order[p])]);
    // The leaf adjacency joins leaves of one sheet only, and joins each leaf to some.
    LeafFitStats stats;
    const std::vector<Vec3> v = fit_leaves(pts, tree, stats);
    const LeafAdjacency adj = leaf_adjacency(renumber(graph, tree.order), tree);
    for (size_t a = 0; a < adj.graph.size(); ++a) {
        EXPECT_GT(adj.graph.end(a) - adj.graph.begin(a), 0) << "leaf " << a;
        for (const int32_t* t = adj.graph.begin(a); t != adj.graph.end(a); ++t) {
            EXPECT_EQ(v[a].z() > 0.5 * gap, v[size_t(*t)].z() > 0.5 * gap);
            EXPECT_EQ(adj.weight(int32_t(a), *t), adj.weight(*t, int32_t(a)));
            EXPECT_GT(adj.weight(int32_t(a), *t), 0);
        }
    }
}

TEST(SurfaceTree, WeightsGiveHeavierRegionsMoreLeaves) {
    // A unit square whose right half weighs four times as much: its share of leaves grows from a
    // half to about four fifths.
    std::vector<Vec3f> pts = to_float(flat_square(8000));
    const SampleGraph graph = sample_graph(pts);
    std::vector<float> w(pts.size());
    for (size_t i = 0; i < pts.size(); ++i) w[i] = pts[i].x() > 0.0f ? 4.0f : 1.0f;
    KdTreeOptions o;
    o.graph = &graph;
    o.weights = &w;
    const KdTree tree = build_kdtree(pts, 64, o);
    LeafFitStats stats;
    const std::vector<Vec3> v = fit_leaves(pts, tree, stats);
    int right = 0;
    for (const Vec3& p : v) right += p.x() > 0.0;
    EXPECT_GT(right, int(0.72 * double(v.size())));
    EXPECT_LT(right, int(0.88 * double(v.size())));
    for (int32_t id : tree.leaves) EXPECT_GT(tree.nodes[size_t(id)].end, tree.nodes[size_t(id)].begin);
}

TEST(SurfaceTree, CurvatureWeightsAreOneOnAPlaneAndHigherOnAThinTube) {
    // A flat square beside a thin tube of radius 0.03 (its leaves, 0.09 wide, would wrap it).
    std::vector<Vec3> cloud = flat_square(6000);
    Rng rng(5);
    for (int i = 0; i < 2000; ++i) {
        const double t = rng.uniform(0.0, 2.0 * M_PI), s = rng.uniform(-1.0, 1.0);
        cloud.emplace_back(s, 3.0 + 0.03 * std::cos(t), 0.03 * std::sin(t));
    }
    const std::vector<Vec3f> pts = to_float(cloud);
    const SampleGraph graph = sample_graph(pts);
    const std::vector<float> w = curvature_weights(pts, graph, 128);
    double plane = 0.0, tube = 0.0;
    for (size_t i = 0; i < 6000; ++i) plane += w[i];
    for (size_t i = 6000; i < w.size(); ++i) tube += w[i];
    plane /= 6000.0;
    tube /= double(w.size() - 6000);
    EXPECT_LT(plane, 1.05);
    EXPECT_GT(tube, 3.0 * plane);
    for (float x : w) {
        EXPECT_GE(x, 1.0f);
        EXPECT_LE(x, 8.0f);
    }
}

TEST(ForestInterconnection, LeavesApartWhatTheSamplesDoNotJoin) {
    // Two sheets: two disks, each vertex once on one loop; one sheet: one disk.
    for (const double gap : {0.08, -1.0}) {
        std::vector<Vec3> cloud = gap > 0.0 ? two_sheets(4000, gap) : flat_square(8000);
        std::vector<Vec3f> pts = to_float(cloud);
        SampleGraphOptions separate;  // the sheets as two separate surfaces: their pieces not linked
        separate.link_pieces = false;
        const SampleGraph graph = sample_graph(pts, separate);
        KdTreeOptions o;
        o.graph = &graph;
        const KdTree tree = build_kdtree(pts, 64, o);
        LeafFitStats stats;
        const std::vector<Vec3> v = fit_leaves(pts, tree, stats);
        const LeafAdjacency adj = leaf_adjacency(renumber(graph, tree.order), tree);
        std::vector<Quad> tiles = build_tiles(tree, v, &adj);
        orient_tiles(v, tiles);
        InterconnectOptions io;
        io.keep_orientation = true;
        io.adjacency = &adj;
        const InterconnectResult r = interconnect(tree, v, std::move(tiles), io);
        EXPECT_EQ(r.loops.size(), gap > 0.0 ? 2u : 1u);
        EXPECT_EQ(int64_t(r.quads.size()), 2 * 64 - int64_t(r.loops.size()));
        std::vector<int> seen(v.size(), 0);
        for (const BoundaryLoop& loop : r.loops)
            for (const BoundaryEdge& e : loop) ++seen[size_t(e.from)];
        for (int s : seen) EXPECT_EQ(s, 1);
        // Every connector's two new edges join adjacent leaves, on one sheet.
        for (size_t f = 64; f < r.quads.size(); ++f) {
            const Quad& q = r.quads[f];
            for (int k = 0; k < 4; ++k) {
                const int32_t a = q[size_t(k)], b = q[size_t((k + 1) % 4)];
                if (gap > 0.0) {
                    EXPECT_EQ(v[size_t(a)].z() > 0.5 * gap, v[size_t(b)].z() > 0.5 * gap);
                }
            }
        }
        // Unequal orientation flags are refused.
        InterconnectOptions flip = io;
        flip.keep_orientation = false;
        EXPECT_THROW(interconnect(tree, v, build_tiles(tree, v, &adj), flip), InvalidInput);
    }
}

TEST(FillUpAlongTheSurface, ClosesASphereWithNoQuadOffItAndNoIntersection) {
    std::vector<Vec3f> pts = to_float(sphere(20000));
    const SampleGraph graph = sample_graph(pts);
    KdTreeOptions o;
    o.graph = &graph;
    const KdTree tree = build_kdtree(pts, 128, o);
    LeafFitStats stats;
    Mesh mesh;
    mesh.vertices = fit_leaves(pts, tree, stats);
    const LeafAdjacency adj = leaf_adjacency(renumber(graph, tree.order), tree);
    std::vector<Quad> tiles = build_tiles(tree, mesh.vertices, &adj);
    orient_tiles(pts, tree, mesh.vertices, tiles);
    InterconnectOptions io;
    io.keep_orientation = true;
    io.adjacency = &adj;
    InterconnectResult r = interconnect(tree, mesh.vertices, std::move(tiles), io);
    mesh.quads = std::move(r.quads);
    FillUpOptions fo;
    fo.adjacency = &adj;
    const FillUpStats st = fill_up(mesh, r.loops, fo);
    const MeshCheck c = check_mesh(mesh);
    EXPECT_TRUE(c.watertight && c.manifold && c.oriented && c.quads_only);
    EXPECT_EQ(c.genus, 0);
    EXPECT_EQ(c.components, 1);
    (void)st;
    // No quad spans the inside: every face's centre lies near the unit sphere.
    for (const Quad& q : mesh.quads) {
        Vec3 c = Vec3::Zero();
        for (int32_t i : q) c += 0.25 * mesh.vertices[size_t(i)];
        EXPECT_NEAR(c.norm(), 1.0, 0.05);
    }
    EXPECT_EQ(count_self_intersections(mesh).count, 0);
}

TEST(FaceGrid, FindsAQuadThroughAFaceAndIgnoresItsNeighbours) {
    Mesh m = cube_grid(4, true);
    const FaceGrid grid(m, 0.5);
    for (size_t f = 0; f < m.quads.size(); ++f) EXPECT_FALSE(grid.meets(m.quads[f], int32_t(f))) << f;
    // A quad from the centre out through one face: it meets that face (or its neighbours), but
    // shares no vertex with them.
    m.vertices.push_back(Vec3(0.0, 0.0, 0.0));
    m.vertices.push_back(Vec3(0.1, 0.0, 0.0));
    m.vertices.push_back(Vec3(0.1, 0.0, 3.0));
    m.vertices.push_back(Vec3(0.0, 0.0, 3.0));
    const int32_t n = int32_t(m.vertices.size());
    EXPECT_TRUE(grid.meets({n - 4, n - 3, n - 2, n - 1}));
    // The same quad kept inside the cube meets nothing.
    m.vertices[size_t(n - 2)].z() = 0.2;
    m.vertices[size_t(n - 1)].z() = 0.2;
    EXPECT_FALSE(grid.meets({n - 4, n - 3, n - 2, n - 1}));
}

TEST(SampleSurface, ProjectsOntoTheSheetOnItsSide) {
    // Two planes 0.02 apart, closer than the fit's neighbourhood is wide (about 0.035): a point
    // between them goes onto the one its outward side faces, and without a side between them.
    std::vector<Vec3f> pts;
    Rng rng(3);
    for (int s = 0; s < 2; ++s)
        for (int i = 0; i < 20000; ++i)
            pts.emplace_back(float(rng.uniform(-1.0, 1.0)), float(rng.uniform(-1.0, 1.0)), float(0.02 * s));
    const SampleSurface surface(pts);
    const Vec3 p(0.1, 0.2, 0.008), up(0.0, 0.0, 1.0), down(0.0, 0.0, -1.0);
    Vec3 a, b, c;
    ASSERT_TRUE(surface.project(p, a, nullptr, &up));
    ASSERT_TRUE(surface.project(p, b, nullptr, &down));
    ASSERT_TRUE(surface.project(p, c));
    EXPECT_NEAR(a.z(), 0.02, 0.002);
    EXPECT_NEAR(b.z(), 0.0, 0.002);
    EXPECT_GT(c.z(), 0.003);
    EXPECT_LT(c.z(), 0.017);
}
