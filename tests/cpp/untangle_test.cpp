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

namespace {

//! The clouds.h torus (radii 1 and 0.35, 48 by 24 quads) with the rows of vertices on either side
//! of its inner equator swapped: a pleat all around the inner ring, an annulus of 96 folded faces
//! between two stretched bands. No disk holds it.
Mesh pleated_torus() {
    const int n = 48, m = 24;
    Mesh t = torus(n, m, 1.0, 0.35);
    for (int i = 0; i < n; ++i) std::swap(t.vertices[size_t(i * m + 11)], t.vertices[size_t(i * m + 13)]);
    return t;
}

//! Samples on that torus: a regular grid of 300 by 100 parameter values, slightly staggered.
std::vector<Vec3f> torus_samples() {
    std::vector<Vec3f> s;
    for (int i = 0; i < 300; ++i)
        for (int j = 0; j < 100; ++j) {
            const double u = 2 * M_PI * (i + 0.5 * (j % 2)) / 300, v = 2 * M_PI * j / 100;
            s.emplace_back(float((1.0 + 0.35 * std::cos(v)) * std::cos(u)), float((1.0 + 0.35 * std::cos(v)) * std::sin(u)),
                           float(0.35 * std::sin(v)));
        }
    return s;
}

double off_torus(const Vec3& p) {
    return std::abs(std::hypot(std::hypot(p.x(), p.y()) - 1.0, p.z()) - 0.35);
}

}  // namespace

TEST(UnfoldOnSamples, OpensAPleatAroundATorusInnerRingThatTheUntanglingCannot) {
    const std::vector<Vec3f> samples = torus_samples();
    const SampleSurface surface(samples);
    const OrientedSamples oriented = oriented_samples(surface);
    const Mesh pleated = pleated_torus();
    EXPECT_EQ(count(folded_faces(pleated, references(pleated, samples))), 96);

    Mesh untangled = pleated;
    const UntangleStats u = untangle(untangled, surface, oriented);
    EXPECT_GT(u.not_disk, 0);
    EXPECT_GT(u.folded_after, 0);

    Mesh m = pleated;
    const SampleUnfoldStats stats = unfold_on_samples(m, surface, oriented, std::vector<uint8_t>(m.quads.size(), 1));
    EXPECT_GE(stats.kept, 1);
    EXPECT_LE(stats.kept, stats.tried);
    EXPECT_EQ(count(folded_faces(m, references(m, samples))), 0);
    EXPECT_EQ(m.quads, pleated.quads);
    for (const Vec3& p : m.vertices) EXPECT_LT(off_torus(p), 0.005);
    expect_closed(m, 1);
    // Deterministic.
    Mesh again = pleated;
    unfold_on_samples(again, surface, oriented, std::vector<uint8_t>(m.quads.size(), 1));
    EXPECT_EQ(again.vertices, m.vertices);
}

TEST(UnfoldOnSamples, LeavesFoldsAwayFromTheTargetAlone) {
    const std::vector<Vec3f> samples = torus_samples();
    const SampleSurface surface(samples);
    const OrientedSamples oriented = oriented_samples(surface);
    Mesh m = pleated_torus();
    const Mesh before = m;
    // Only a face on the outer equator, far from the pleat, is targeted.
    std::vector<uint8_t> target(m.quads.size(), 0);
    target[0] = 1;
    const SampleUnfoldStats stats = unfold_on_samples(m, surface, oriented, target);
    EXPECT_EQ(stats.tried, 0);
    EXPECT_EQ(m.vertices, before.vertices);
    // A clean mesh is left alone whatever the target.
    Mesh clean = torus(48, 24, 1.0, 0.35);
    const Mesh clean_before = clean;
    EXPECT_EQ(unfold_on_samples(clean, surface, oriented, std::vector<uint8_t>(clean.quads.size(), 1)).tried, 0);
    EXPECT_EQ(clean.vertices, clean_before.vertices);
}

TEST(UnfoldOnSamples, OpensFacesStandingSteeplyAcrossTheSurfaceOnlyWhenAsked) {
    const std::vector<Vec3f> samples = torus_samples();
    const SampleSurface surface(samples);
    const OrientedSamples oriented = oriented_samples(surface);
    // A vertex on the outer equator raised 1.0 along its normal: its four quads stand at more than
    // 70 degrees to the surface, none folded.
    Mesh spiked = torus(48, 24, 1.0, 0.35);
    spiked.vertices[0].x() += 1.0;
    const std::vector<Vec3> reference = references(spiked, samples);
    EXPECT_EQ(count(folded_faces(spiked, reference)), 0);
    int steep = 0;
    for (size_t f = 0; f < spiked.quads.size(); ++f) steep += quad_normal(spiked.vertices, spiked.quads[f]).dot(reference[f]) < 0.34;
    EXPECT_EQ(steep, 4);
    const std::vector<uint8_t> target(spiked.quads.size(), 1);

    Mesh folds_only = spiked;
    EXPECT_EQ(unfold_on_samples(folds_only, surface, oriented, target).tried, 0);
    EXPECT_EQ(folds_only.vertices, spiked.vertices);

    Mesh m = spiked;
    SampleUnfoldOptions o;
    o.steep_cosine = 0.34;
    const SampleUnfoldStats stats = unfold_on_samples(m, surface, oriented, target, o);
    EXPECT_GE(stats.kept, 1);
    EXPECT_LT(off_torus(m.vertices[0]), 0.005);
    const std::vector<Vec3> after = references(m, samples);
    for (size_t f = 0; f < m.quads.size(); ++f) EXPECT_GT(quad_normal(m.vertices, m.quads[f]).dot(after[f]), 0.34);
    EXPECT_EQ(m.quads, spiked.quads);
    expect_closed(m, 1);
}

TEST(UnfoldOnSamples, RejectsNegativeOptionsAndATargetOfTheWrongSize) {
    const std::vector<Vec3f> samples = torus_samples();
    const SampleSurface surface(samples);
    Mesh m = pleated_torus();
    SampleUnfoldOptions o;
    o.rounds = -1;
    EXPECT_THROW(unfold_on_samples(m, surface, oriented_samples(surface), std::vector<uint8_t>(m.quads.size(), 1), o),
                 InvalidInput);
    EXPECT_THROW(unfold_on_samples(m, surface, oriented_samples(surface), std::vector<uint8_t>(3, 1)), InvalidInput);
}
