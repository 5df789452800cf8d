// Reconnection of bad quads: an edge turned the wrong way in a regular grid leaves two quads with a
// flat corner each; the stage turns an edge back (the corner repair alone would bend them instead:
// the bad quads it cannot mend, on clean clouds and real scans, are in tests/python), keeps the
// face count and every guarantee, leaves a clean mesh and a base too folded for it alone, and is
// deterministic.
#include "reconnect.h"

#include "exceptions.h"
#include "self_intersection.h"
#include "opt_helpers.h"
#include "singularity.h"
#include "untangle.h"

#include <gtest/gtest.h>

#include <algorithm>

using namespace scanquad;
using namespace scanquad::test;

namespace {

// A quad's corners from its smallest index on: the same quad whatever corner it starts at.
Quad canonical(Quad q) {
    std::rotate(q.begin(), std::min_element(q.begin(), q.end()), q.end());
    return q;
}

std::vector<Quad> canonical_sorted(const Mesh& m) {
    std::vector<Quad> out;
    for (const Quad& q : m.quads) out.push_back(canonical(q));
    std::sort(out.begin(), out.end());
    return out;
}

// The face holding the directed edge a -> b, or -1.
int32_t face_with_edge(const Mesh& m, int32_t a, int32_t b) {
    for (size_t f = 0; f < m.quads.size(); ++f)
        for (int k = 0; k < 4; ++k)
            if (m.quads[f][size_t(k)] == a && m.quads[f][size_t((k + 1) % 4)] == b) return int32_t(f);
    return -1;
}

// Turns an edge between two quads of the cube's side at `height` (z) the wrong way: the two quads
// (u v a b) and (v u c d) become (a b u c) and (c d v a). The hexagon's corners u and v lie in the
// middle of its long sides, so each new quad has a flat corner there.
Mesh with_edge_turned(Mesh m, double height) {
    // The quad of that side nearest to the side's middle (x = y = 0.45: the grid has none there).
    int32_t f = -1;
    double nearest = HUGE_VAL;
    for (size_t g = 0; g < m.quads.size(); ++g) {
        bool on_side = true;
        Vec3 c = Vec3::Zero();
        for (int32_t v : m.quads[g]) {
            on_side = on_side && std::abs(m.vertices[size_t(v)].z() - height) < 1e-9;
            c += 0.25 * m.vertices[size_t(v)];
        }
        const double d = std::hypot(c.x() - 0.45, c.y() - 0.45);
        if (on_side && d < nearest) nearest = d, f = int32_t(g);
    }
    const Quad q = m.quads[size_t(f)];
    for (int k = 0; k < 4; ++k) {
        const int32_t u = q[size_t(k)], v = q[size_t((k + 1) % 4)];
        const int32_t a = q[size_t((k + 2) % 4)], b = q[size_t((k + 3) % 4)];
        const Vec3 e = m.vertices[size_t(v)] - m.vertices[size_t(u)];
        const int32_t g = face_with_edge(m, v, u);
        if (g < 0 || std::abs(e.y()) > 0.3 * std::abs(e.x())) continue;  // the edge along x
        const Quad r = m.quads[size_t(g)];
        int l = 0;
        while (r[size_t(l)] != u) ++l;
        const int32_t c = r[size_t((l + 1) % 4)], d = r[size_t((l + 2) % 4)];
        m.quads[size_t(f)] = Quad{a, b, u, c};
        m.quads[size_t(g)] = Quad{c, d, v, a};
        return m;
    }
    ADD_FAILURE() << "no edge to turn";
    return m;
}

// The samples of the cube [0,1]^3, their surface and orientation, made once for all the tests.
struct CubeScan {
    std::vector<Vec3f> samples = cube_samples(60000);
    SampleSurface surface{samples};
    OrientedSamples oriented = oriented_samples(surface);
};

const CubeScan& cube_scan() {
    static const CubeScan scan;
    return scan;
}

// Expects `m` to be `input` unchanged.
void expect_unchanged(const Mesh& m, const Mesh& input) {
    EXPECT_EQ(m.quads, input.quads);
    EXPECT_EQ(m.vertices, input.vertices);
}

}  // namespace

TEST(Reconnect, TurnsBackAnEdgeThatLeavesFlatCorners) {
    const auto& [samples, surface, oriented] = cube_scan();
    const Mesh grid = grid_cube(3);  // 8 by 8 quads a side
    const Mesh turned = with_edge_turned(grid, 1.0);
    expect_closed(turned);
    EXPECT_EQ(bad_quads(turned), 2);
    EXPECT_EQ(valence_deviation(turned), valence_deviation(grid) + 4);

    Mesh m = turned;
    const ReconnectStats stats = reconnect_bad_quads(m, surface, oriented);
    EXPECT_EQ(stats.bad_before, 2);
    EXPECT_EQ(stats.bad_after, 0);
    EXPECT_EQ(bad_quads(m), 0);
    EXPECT_GE(stats.kept, 1);
    EXPECT_GE(stats.tried, stats.kept);
    EXPECT_FALSE(stats.reverted);
    expect_closed(m);
    EXPECT_EQ(m.quads.size(), grid.quads.size());
    // Of the rotations that mend both quads, the one back to the grid has the fewest irregular vertices.
    EXPECT_EQ(canonical_sorted(m), canonical_sorted(grid));
    EXPECT_EQ(valence_deviation(m), valence_deviation(grid));
    // Deterministic.
    Mesh again = turned;
    reconnect_bad_quads(again, surface, oriented);
    EXPECT_EQ(again.quads, m.quads);
    EXPECT_EQ(again.vertices, m.vertices);
}

TEST(Reconnect, KeepsTheSamplesWithinTheDistanceBound) {
    const auto& [samples, surface, oriented] = cube_scan();
    Mesh m = with_edge_turned(grid_cube(3), 1.0);
    const double before = surface_distance(samples, m).mean;
    const ReconnectStats stats = reconnect_bad_quads(m, surface, oriented);  // 5% by default
    EXPECT_EQ(stats.bad_after, 0);
    EXPECT_FALSE(stats.reverted);
    EXPECT_GT(stats.mean_before, 0.0);
    EXPECT_LE(stats.mean_after, 1.05 * stats.mean_before);
    EXPECT_LE(surface_distance(samples, m).mean, 1.05 * before);
    // A bound no rotation can meet (the samples twice as near) keeps the mesh as it was.
    Mesh tight = with_edge_turned(grid_cube(3), 1.0);
    const Mesh input = tight;
    ReconnectOptions o;
    o.max_distance_growth = -0.5;
    const ReconnectStats none = reconnect_bad_quads(tight, surface, oriented, o);
    EXPECT_EQ(none.kept, 0);
    EXPECT_EQ(none.bad_after, 2);
    expect_unchanged(tight, input);
}

TEST(Reconnect, LeavesACleanMeshAndATooFoldedOneAlone) {
    const auto& [samples, surface, oriented] = cube_scan();
    Mesh clean = grid_cube(3);
    const Mesh grid = clean;
    const ReconnectStats none = reconnect_bad_quads(clean, surface, oriented);
    EXPECT_EQ(none.bad_before, 0);
    EXPECT_EQ(none.tried, 0);
    expect_unchanged(clean, grid);
    // The folded block on the top side (4 of 384 quads face inward) and a turned edge on the bottom:
    // with a share of folded quads allowed below theirs, nothing is tried.
    Mesh folded = with_edge_turned(folded_cube(), 0.0);
    const Mesh input = folded;
    ReconnectOptions o;
    o.max_folded_share = 0.01;
    const ReconnectStats skipped = reconnect_bad_quads(folded, surface, oriented, o);
    EXPECT_EQ(skipped.folded, 4);
    EXPECT_EQ(skipped.tried, 0);
    expect_unchanged(folded, input);
    // With the default share the turned edge is mended.
    const ReconnectStats mended = reconnect_bad_quads(folded, surface, oriented);
    EXPECT_GE(mended.kept, 1);
    EXPECT_LT(mended.bad_after, mended.bad_before);
    expect_closed(folded);
}

TEST(Reconnect, RejectsWrongInput) {
    const auto& [samples, surface, oriented] = cube_scan();
    Mesh m = with_edge_turned(grid_cube(2), 1.0);
    ReconnectOptions o;
    o.rounds = -1;
    EXPECT_THROW(reconnect_bad_quads(m, surface, oriented, o), InvalidInput);
    o = ReconnectOptions();
    o.reference_neighbors = 0;
    EXPECT_THROW(reconnect_bad_quads(m, surface, oriented, o), InvalidInput);
    o = ReconnectOptions();
    o.max_distance_growth = -1.0;
    EXPECT_THROW(reconnect_bad_quads(m, surface, oriented, o), InvalidInput);
    o = ReconnectOptions();
    o.max_folded_share = 1.5;
    EXPECT_THROW(reconnect_bad_quads(m, surface, oriented, o), InvalidInput);
    OrientedSamples wrong = oriented;
    wrong.normals.pop_back();
    EXPECT_THROW(reconnect_bad_quads(m, surface, wrong), InvalidInput);
}

TEST(Reconnect, ThePipelineReportsWhatItReconnected) {
    // A sphere's raw output (the paper's): bad quads to reconnect.
    const std::vector<Vec3> cloud = sphere(20000);
    Options o;
    o.target_faces = 500;
    o.reconnect_bad_quads = true;
    Report r;
    const Mesh m = run_pipeline(cloud, o, &r);
    o.reconnect_bad_quads = false;
    Report plain_report;
    const Mesh plain = run_pipeline(cloud, o, &plain_report);
    EXPECT_EQ(m.quads.size(), plain.quads.size());
    EXPECT_GE(r.reconnected_edges, 1);
    EXPECT_EQ(plain_report.reconnected_edges, 0);
    EXPECT_LT(bad_quads(m), bad_quads(plain));
    expect_closed(m, 0);
    const auto has = [](const Report& rep, const char* stage) {
        return std::any_of(rep.seconds.begin(), rep.seconds.end(), [&](const auto& s) { return s.first == stage; });
    };
    EXPECT_TRUE(has(r, "reconnect"));
    EXPECT_FALSE(has(plain_report, "reconnect"));
}

TEST(Reconnect, RefusesRotationsThatMakeFacesIntersect) {
    // A flat ellipsoid built along the surface at 2000 faces (the quality preset's construction and
    // smoothing, no reconnection yet): some of its best rotations would make faces intersect.
    const std::vector<Vec3> cloud = ellipsoid(20000, Vec3(3.0, 1.0, 0.3));
    Options o;
    o.target_faces = 2000;
    o.adaptive = o.regular_reduction = true;
    o.rectify_iterations = 3;
    o.smooth_iterations = 20;
    o.fill_weight_size = 0.5;
    o.subdivision_levels = 1;
    o.project_subdivision = true;
    o.reduce_singularities = o.repair_corners = o.surface_adjacency = true;
    const Mesh base = run_pipeline(cloud, o);
    ASSERT_GT(bad_quads(base), 0);
    const std::vector<Vec3f> samples = to_float(cloud);
    const SampleSurface surface(samples);
    const OrientedSamples oriented = oriented_samples(surface);
    const int64_t before = count_self_intersections(base).count;
    ReconnectOptions ro;
    ro.no_new_intersections = true;
    Mesh refusing = base;
    const ReconnectStats r = reconnect_bad_quads(refusing, surface, oriented, ro);
    EXPECT_GE(r.kept, 1);
    EXPECT_GE(r.refused_intersections, 1);
    EXPECT_LE(count_self_intersections(refusing).count, before);
    ro.no_new_intersections = false;
    Mesh free = base;
    const ReconnectStats f = reconnect_bad_quads(free, surface, oriented, ro);
    EXPECT_EQ(f.refused_intersections, 0);
    EXPECT_GT(count_self_intersections(free).count, before);  // what the refusals keep out
}
