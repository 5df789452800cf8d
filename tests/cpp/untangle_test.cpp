// Untangling: folded regions are found against the samples' oriented normals and re-embedded
// fold-free; the topology never changes, a clean mesh is left alone, the result is deterministic.
#include "untangle.h"

#include "exceptions.h"
#include "opt_helpers.h"

#include <gtest/gtest.h>

using namespace scanquad;
using namespace scanquad::test;

namespace {

int64_t count(const std::vector<uint8_t>& flags) {
    int64_t n = 0;
    for (uint8_t f : flags) n += f;
    return n;
}

std::vector<Vec3> references(const Mesh& m, const std::vector<Vec3f>& samples) {
    std::vector<Vec3> points;
    for (const Vec3f& p : samples) points.push_back(p.cast<double>());
    return reference_normals(m, points, oriented_normals(points));
}

}  // namespace

TEST(Untangle, FindsTheFoldedFacesOfAFoldedCube) {
    const std::vector<Vec3f> samples = cube_samples(20000);
    EXPECT_EQ(count(folded_faces(grid_cube(3), references(grid_cube(3), samples))), 0);
    const Mesh m = folded_cube();
    EXPECT_GE(count(folded_faces(m, references(m, samples))), 4);  // the 2 by 2 faces inside the block
}

TEST(Untangle, UnfoldsAFoldedCubeKeepingItsTopology) {
    Mesh m = folded_cube();
    const Mesh before = m;
    const std::vector<Vec3f> samples = cube_samples(20000);
    const SampleSurface surface(samples);
    const UntangleStats stats = untangle(m, surface);
    EXPECT_GE(stats.folded_before, 4);
    EXPECT_GE(stats.regions, 1);
    EXPECT_EQ(stats.untangled, stats.regions);
    EXPECT_EQ(stats.folded_after, 0);
    EXPECT_EQ(m.quads, before.quads);
    EXPECT_EQ(m.vertices.size(), before.vertices.size());
    EXPECT_EQ(count(folded_faces(m, references(m, samples))), 0);
    for (const Quad& q : m.quads) EXPECT_GT(min_corner_sine(m.vertices, q), 0.0);
    for (const Vec3& p : m.vertices) EXPECT_LT(surface.nearest_distance(p), 0.05);
    expect_closed(m);
}

TEST(Untangle, LeavesACleanMeshAlone) {
    Mesh m = grid_cube(3);
    const Mesh before = m;
    const std::vector<Vec3f> samples = cube_samples(20000);
    const SampleSurface surface(samples);
    const UntangleStats stats = untangle(m, surface);
    EXPECT_EQ(stats.folded_before, 0);
    EXPECT_EQ(stats.untangled, 0);
    EXPECT_EQ(m.quads, before.quads);
    EXPECT_EQ(m.vertices, before.vertices);
}

TEST(Untangle, IsDeterministic) {
    const std::vector<Vec3f> samples = cube_samples(20000);
    const SampleSurface surface(samples);
    Mesh a = folded_cube(), b = folded_cube();
    UntangleOptions o;
    o.threads = 1;
    untangle(a, surface, o);
    o.threads = 2;  // the samples' orientation gives the same result for any thread count
    untangle(b, surface, o);
    EXPECT_EQ(a.vertices, b.vertices);
    EXPECT_EQ(a.quads, b.quads);
}

TEST(Untangle, RejectsNegativeOptions) {
    Mesh m = grid_cube(1);
    const std::vector<Vec3f> samples = cube_samples(2000);
    const SampleSurface surface(samples);
    UntangleOptions o;
    o.grow_rings = -1;
    EXPECT_THROW(untangle(m, surface, o), InvalidInput);
}

TEST(Untangle, PipelineKeepsEveryGuarantee) {
    const std::vector<std::vector<Vec3>> clouds = {sphere(6000), ellipsoid(6000, Vec3(1.0, 0.6, 0.3)),
                                                    noisy(sphere(6000), 0.01), cube_surface(6000)};
    for (const auto& cloud : clouds) {
        Options o;
        o.target_faces = 300;
        o.reduce_singularities = true;
        o.untangle = true;
        o.smooth_iterations = 3;
        Report r;
        const Mesh m = run_pipeline(cloud, o, &r);
        EXPECT_EQ(r.faces, int64_t(m.quads.size()));
        EXPECT_GE(r.folded_faces, 0);
        EXPECT_LE(r.untangled_regions, r.folded_faces);
        expect_closed(m);
    }
}
