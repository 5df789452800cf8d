// Singularity reduction: every operation keeps the mesh closed, manifold, oriented and quad-only
// with its genus and components; the valence deviation goes down; nothing folds.
#include "singularity.h"

#include "exceptions.h"
#include "opt_helpers.h"

#include <gtest/gtest.h>

using namespace scanquad;
using namespace scanquad::test;

namespace {

// Rotates the edge from corner k to k+1 of face f1 of a closed mesh towards the hexagon's
// diagonal a-c (see singularity.h): a hand-made singularity pair for the tests.
void rotate_edge(Mesh& m, size_t f1, int k) {
    const Quad q1 = m.quads[f1];
    const int32_t u = q1[size_t(k)], v = q1[size_t((k + 1) % 4)], a = q1[size_t((k + 2) % 4)], b = q1[size_t((k + 3) % 4)];
    for (size_t f2 = 0; f2 < m.quads.size(); ++f2) {
        const Quad& q = m.quads[f2];
        for (int l = 0; l < 4; ++l)
            if (q[size_t(l)] == v && q[size_t((l + 1) % 4)] == u) {
                const int32_t c = q[size_t((l + 2) % 4)], d = q[size_t((l + 3) % 4)];
                m.quads[f1] = {a, b, u, c};
                m.quads[f2] = {c, d, v, a};
                return;
            }
    }
    FAIL() << "no twin face";
}

}  // namespace

TEST(Singularity, ValenceDeviationOfACube) {
    EXPECT_EQ(valence_deviation(cube()), 8);            // eight valence-3 corners
    EXPECT_EQ(valence_deviation(grid_cube(2)), 8);
}

TEST(Singularity, UndoesAnEdgeRotationOnAGridCube) {
    Mesh m = grid_cube(2);  // 4 by 4 quads per side
    const std::vector<Vec3f> samples = cube_samples(30000);
    const SampleSurface surface(samples);
    // An edge inside one side, between two valence-4 vertices.
    const std::vector<int> val = valences(m);
    bool done = false;
    for (size_t f = 0; f < m.quads.size() && !done; ++f)
        for (int k = 0; k < 4 && !done; ++k) {
            const Quad& q = m.quads[f];
            bool all4 = true;
            for (int32_t i : q) all4 &= val[size_t(i)] == 4;
            if (!all4) continue;
            rotate_edge(m, f, k);
            done = true;
        }
    ASSERT_TRUE(done);
    expect_closed(m);
    const int64_t perturbed = valence_deviation(m);
    ASSERT_GT(perturbed, 8);
    std::vector<Box3> boxes;
    const SingularityStats stats = reduce_singularities(m, surface, boxes, SingularityOptions{});
    EXPECT_FALSE(stats.reverted);
    EXPECT_EQ(stats.deviation_before, perturbed);
    EXPECT_LE(stats.deviation_after, 8);
    EXPECT_EQ(valence_deviation(m), stats.deviation_after);
    EXPECT_EQ(boxes.size(), m.vertices.size());
    expect_closed(m);
}

TEST(Singularity, LeavesARegularMeshAlone) {
    Mesh m = grid_cube(2);
    const Mesh before = m;
    const std::vector<Vec3f> samples = cube_samples(20000);
    const SampleSurface surface(samples);
    std::vector<Box3> boxes;
    const SingularityStats stats = reduce_singularities(m, surface, boxes, SingularityOptions{});
    EXPECT_EQ(stats.rotations + stats.collapses + stats.doublets, 0);
    EXPECT_EQ(m.quads, before.quads);
    EXPECT_EQ(m.vertices, before.vertices);
}

TEST(Singularity, KeepsTheGenusOfATorus) {
    Mesh t;
    ASSERT_TRUE(subdivide_catmull_clark(torus(8, 6), 1, t));
    rotate_edge(t, 5, 0);
    rotate_edge(t, 40, 1);
    std::vector<Vec3f> samples;
    for (const Vec3& p : t.vertices) samples.push_back(p.cast<float>());
    const SampleSurface surface(samples);
    std::vector<Box3> boxes;
    const int64_t before = valence_deviation(t);
    const SingularityStats stats = reduce_singularities(t, surface, boxes, SingularityOptions{});
    EXPECT_FALSE(stats.reverted);
    EXPECT_LT(valence_deviation(t), before);
    expect_closed(t, 1);
}

// One quad (p0 p1 p2 p3) of the grid cube's top side replaced by a pillow: the vertex v of valence 2
// between a and b of valence 3, all three inside the quad; removing v would leave a and b at 2.
Mesh pillow_cube(int32_t& doublet) {
    Mesh m = grid_cube(2);
    size_t top = m.quads.size();
    for (size_t f = 0; f < m.quads.size() && top == m.quads.size(); ++f) {
        bool inside = true;
        for (int32_t v : m.quads[f]) {
            const Vec3& p = m.vertices[size_t(v)];
            inside &= std::abs(p.z() - 1.0) < 1e-9 && std::min(p.x(), p.y()) > 0.2 && std::max(p.x(), p.y()) < 0.8;
        }
        if (inside) top = f;
    }
    EXPECT_LT(top, m.quads.size());
    const Quad q = m.quads[top];
    const auto at = [&](double s, double t) {  // bilinear in the quad: s along p0-p1, t along p0-p3
        const Vec3 &p0 = m.vertices[size_t(q[0])], &p1 = m.vertices[size_t(q[1])], &p3 = m.vertices[size_t(q[3])];
        return Vec3(p0 + s * (p1 - p0) + t * (p3 - p0));
    };
    const int32_t v = int32_t(m.vertices.size()), a = v + 1, b = v + 2;
    m.vertices.push_back(at(0.5, 0.5));
    m.vertices.push_back(at(0.6, 0.4));
    m.vertices.push_back(at(0.4, 0.6));
    const int32_t d = q[0], x = q[1], c = q[2], y = q[3];
    m.quads[top] = {v, a, c, b};
    m.quads.push_back({v, b, d, a});
    m.quads.push_back({c, a, d, x});
    m.quads.push_back({d, b, c, y});
    doublet = v;
    return m;
}

TEST(Singularity, RetilesADoubletAndKeepsTheFaceCount) {
    int32_t doublet = -1;
    const Mesh pillow = pillow_cube(doublet);
    expect_closed(pillow);
    ASSERT_EQ(valences(pillow)[size_t(doublet)], 2);
    const int64_t faces = int64_t(pillow.quads.size());
    const std::vector<Vec3f> samples = cube_samples(30000);
    const SampleSurface surface(samples);
    for (int passes : {0, 60}) {  // 0: no sweep, so the retiling alone removes the doublet
        SCOPED_TRACE(passes);
        SingularityOptions o;
        o.max_passes = passes;
        o.target_faces = faces;  // the retiling adds a face, a collapse elsewhere takes it
        Mesh m = pillow;
        std::vector<Box3> boxes;
        const SingularityStats stats = reduce_singularities(m, surface, boxes, o);
        EXPECT_FALSE(stats.reverted);
        EXPECT_EQ(int64_t(m.quads.size()), faces);
        EXPECT_EQ(boxes.size(), m.vertices.size());
        for (int v : valences(m)) EXPECT_GE(v, 3);
        EXPECT_LT(stats.deviation_after, stats.deviation_before);
        expect_closed(m);
        if (passes == 0) {
            EXPECT_EQ(stats.doublets, 1);
            EXPECT_EQ(stats.collapses, 1);
            // Without a face count to keep, the disc keeps its fifth face.
            Mesh free = pillow;
            boxes.clear();
            o.target_faces = 0;
            EXPECT_EQ(reduce_singularities(free, surface, boxes, o).doublets, 1);
            EXPECT_EQ(int64_t(free.quads.size()), faces + 1);
            for (int v : valences(free)) EXPECT_GE(v, 3);
            expect_closed(free);
        }
    }
}

struct NamedCloud {
    const char* name;
    std::vector<Vec3> points;
    int64_t faces;
};

TEST(Singularity, PipelineLowersDeviationAndKeepsEveryGuarantee) {
    const std::vector<NamedCloud> clouds = {
        {"sphere", sphere(20000), 1000},
        {"noisy sphere", noisy(sphere(20000), 0.02), 1000},
        {"ellipsoid", ellipsoid(20000, Vec3(1, 0.5, 0.3)), 2000},
        {"cube", cube_surface(30000), 2000},
        {"noisy cube", noisy(cube_surface(30000), 0.01), 500},
        {"flat square", flat_square(10000), 400},
        {"lopsided", lopsided_sphere(20000), 800},
        {"small sphere", sphere(200), 30},
    };
    for (const NamedCloud& c : clouds) {
        SCOPED_TRACE(c.name);
        Options o;
        o.target_faces = c.faces;
        const Mesh raw = run_pipeline(c.points, o);
        o.reduce_singularities = true;
        Report r;
        const Mesh m = run_pipeline(c.points, o, &r);
        expect_closed(m);
        const MeshCheck check = check_mesh(m);
        EXPECT_TRUE(check.outward || check.flat);
        EXPECT_EQ(m.vertices.size(), m.quads.size() + 2);
        EXPECT_LE(valence_deviation(m), valence_deviation(raw));
        EXPECT_LE(bad_quads(m, 0.0), bad_quads(raw, 0.0) + 1);
        EXPECT_TRUE(r.warnings.empty()) << r.warnings.front();
        // Deterministic.
        const Mesh again = run_pipeline(c.points, o);
        EXPECT_EQ(again.quads, m.quads);
        EXPECT_EQ(again.vertices, m.vertices);
    }
}

TEST(Singularity, SimplifiesToExactlyTheTargetFaceCount) {
    const std::vector<Vec3f> samples = cube_samples(40000);
    const SampleSurface surface(samples);
    for (int64_t target : {380, 301, 250, 200}) {
        SCOPED_TRACE(target);
        Mesh m = grid_cube(3);  // 8 by 8 quads per side: 384
        std::vector<Box3> boxes;
        SingularityOptions o;
        o.target_faces = target;
        const SingularityStats stats = reduce_singularities(m, surface, boxes, o);
        EXPECT_FALSE(stats.reverted);
        EXPECT_EQ(stats.faces_before, 384);
        EXPECT_EQ(int64_t(m.quads.size()), target);
        EXPECT_EQ(stats.faces_after, target);
        EXPECT_EQ(boxes.size(), m.vertices.size());
        expect_closed(m);
    }
}

TEST(Singularity, SimplifyingATorusKeepsItsGenus) {
    Mesh t;
    ASSERT_TRUE(subdivide_catmull_clark(torus(8, 6), 1, t));  // 192 faces
    std::vector<Vec3f> samples;
    for (const Vec3& p : t.vertices) samples.push_back(p.cast<float>());
    const SampleSurface surface(samples);
    std::vector<Box3> boxes;
    SingularityOptions o;
    o.target_faces = 170;
    const SingularityStats stats = reduce_singularities(t, surface, boxes, o);
    EXPECT_FALSE(stats.reverted);
    EXPECT_EQ(t.quads.size(), 170u);
    expect_closed(t, 1);
}

namespace {

int64_t folded_quads(const Mesh& m, const OrientedSamples& oriented) {
    int64_t n = 0;
    for (uint8_t f : folded_faces(m, reference_normals(m, oriented.points, oriented.normals))) n += f;
    return n;
}

}  // namespace

TEST(Singularity, GivenTheSamplesOrientationSimplifyingRemovesFoldedQuads) {
    const std::vector<Vec3f> samples = cube_samples(40000);
    const SampleSurface surface(samples);
    const OrientedSamples oriented = oriented_samples(surface);
    const Mesh folded = folded_cube();
    const int64_t before = folded_quads(folded, oriented);
    ASSERT_GE(before, 4);  // the 2 by 2 faces inside the block
    SingularityOptions o;
    o.target_faces = 376;  // eight collapses
    Mesh plain = folded;
    std::vector<Box3> boxes;
    reduce_singularities(plain, surface, boxes, o);
    Mesh m = folded;
    boxes.clear();
    o.oriented = &oriented;
    const SingularityStats stats = reduce_singularities(m, surface, boxes, o);
    EXPECT_FALSE(stats.reverted);
    EXPECT_EQ(stats.folded_before, before);
    EXPECT_EQ(stats.folded_after, folded_quads(m, oriented));
    EXPECT_LT(stats.folded_after, before);
    EXPECT_LT(stats.folded_after, folded_quads(plain, oriented));  // the orientation made the difference
    EXPECT_EQ(m.quads.size(), 376u);
    expect_closed(m);
}

TEST(Singularity, GivenTheSamplesOrientationACleanMeshGetsNoFold) {
    const std::vector<Vec3f> samples = cube_samples(40000);
    const SampleSurface surface(samples);
    const OrientedSamples oriented = oriented_samples(surface);
    Mesh m = grid_cube(3);
    std::vector<Box3> boxes;
    SingularityOptions o;
    o.target_faces = 300;
    o.oriented = &oriented;
    const SingularityStats stats = reduce_singularities(m, surface, boxes, o);
    EXPECT_EQ(stats.folded_before, 0);
    EXPECT_EQ(stats.folded_after, 0);
    EXPECT_EQ(folded_quads(m, oriented), 0);
    EXPECT_EQ(m.quads.size(), 300u);
    expect_closed(m);
}

TEST(Singularity, RejectsOrientedSamplesWithoutTheirNormals) {
    const std::vector<Vec3f> samples = cube_samples(2000);
    const SampleSurface surface(samples);
    OrientedSamples oriented = oriented_samples(surface);
    oriented.normals.pop_back();
    Mesh m = grid_cube(2);
    std::vector<Box3> boxes;
    SingularityOptions o;
    o.oriented = &oriented;
    EXPECT_THROW(reduce_singularities(m, surface, boxes, o), InvalidInput);
    o.oriented = nullptr;
    o.reference_neighbors = 0;
    EXPECT_THROW(reduce_singularities(m, surface, boxes, o), InvalidInput);
}
