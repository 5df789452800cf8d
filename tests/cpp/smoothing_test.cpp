// Section 5.2, constrained smoothing: topology unchanged, vertices on the samples' local fit and
// within their samples' neighbourhood, shapes better, distance to the samples not worse.
#include "smoothing.h"

#include "input.h"
#include "kdtree.h"
#include "opt_helpers.h"

#include <gtest/gtest.h>

using namespace scanquad;
using namespace scanquad::test;

TEST(SampleSurface, ProjectsOntoAPlaneAndASphere) {
    const std::vector<Vec3f> flat = to_float(flat_square(4000));
    const SampleSurface plane(flat);
    Vec3 out, n;
    ASSERT_TRUE(plane.project(Vec3(0.1, 0.2, 0.3), out, &n));
    EXPECT_NEAR(out.z(), 0.0, 1e-6);
    EXPECT_NEAR(out.x(), 0.1, 1e-6);
    EXPECT_NEAR(std::abs(n.z()), 1.0, 1e-6);
    const std::vector<Vec3f> ball = to_float(sphere(50000));
    const SampleSurface round(ball);
    ASSERT_TRUE(round.project(Vec3(0.0, 0.0, 1.1), out));
    EXPECT_NEAR(out.norm(), 1.0, 2e-3);
}

TEST(SampleSurface, RefusesCollinearSamples) {
    const std::vector<Vec3f> line = to_float(segment(100, Vec3(0, 0, 0), Vec3(1, 0, 0)));
    const SampleSurface s(line);
    Vec3 out;
    EXPECT_FALSE(s.project(Vec3(0.5, 0.1, 0.0), out));
    EXPECT_EQ(out, Vec3(0.5, 0.1, 0.0));
}

TEST(CornerSine, SquareReflexAndDegenerate) {
    std::vector<Vec3> v{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
    EXPECT_NEAR(min_corner_sine(v, {0, 1, 2, 3}), 1.0, 1e-12);
    v[2] = Vec3(0.2, 0.2, 0);  // a dart: reflex at corner 2
    EXPECT_LT(min_corner_sine(v, {0, 1, 2, 3}), 0.0);
    v[2] = Vec3(0.5, 0.5, 0);  // corner 2 flat (180 degrees)
    EXPECT_NEAR(min_corner_sine(v, {0, 1, 2, 3}), 0.0, 1e-12);
}

TEST(PointTriangle, Distances) {
    const Vec3 a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
    EXPECT_NEAR(point_triangle_distance(Vec3(0.2, 0.2, 0.5), a, b, c), 0.5, 1e-12);
    EXPECT_NEAR(point_triangle_distance(Vec3(-1, 0, 0), a, b, c), 1.0, 1e-12);
    EXPECT_NEAR(point_triangle_distance(Vec3(1, 1, 0), a, b, c), std::sqrt(0.5), 1e-12);
}

TEST(Smoothing, ZeroIterationsChangesNothing) {
    Mesh m = grid_cube(2);
    const Mesh before = m;
    const std::vector<Vec3f> samples = cube_samples(5000);
    const SampleSurface s(samples);
    smooth_constrained(m, s, {}, SmoothingOptions{});
    EXPECT_EQ(m.vertices, before.vertices);
}

TEST(Smoothing, KeepsTopologyAndVerticesInsideTheirBoxes) {
    const std::vector<Vec3> cloud = noisy(sphere(20000), 0.005);
    Options o;
    o.target_faces = 1000;
    Mesh m = run_pipeline(cloud, o);
    const std::vector<Vec3f> samples = to_float(cloud);
    const SampleSurface surface(samples);
    std::vector<Box3> boxes(m.vertices.size());
    for (size_t i = 0; i < boxes.size(); ++i)
        boxes[i] = Box3(m.vertices[i] - Vec3::Constant(0.02), m.vertices[i] + Vec3::Constant(0.02));
    const std::vector<Quad> quads = m.quads;
    SmoothingOptions so;
    so.iterations = 10;
    smooth_constrained(m, surface, boxes, so);
    EXPECT_EQ(m.quads, quads);
    for (size_t i = 0; i < boxes.size(); ++i) EXPECT_TRUE(boxes[i].contains(m.vertices[i])) << i;
    expect_closed(m);
}

TEST(Smoothing, VerticesStayOnTheSurfaceAndShapesImprove) {
    for (const auto& cloud : {sphere(30000), noisy(sphere(30000), 0.01), noisy(ellipsoid(30000, Vec3(1, 0.7, 0.5)), 0.005)}) {
        Options o;
        o.target_faces = 2000;
        const Mesh raw = run_pipeline(cloud, o);
        o.smooth_iterations = 10;
        const Mesh smooth = run_pipeline(cloud, o);
        EXPECT_EQ(smooth.quads, raw.quads);
        expect_closed(smooth);
        EXPECT_TRUE(check_mesh(smooth).outward);
        EXPECT_LE(bad_quads(smooth), bad_quads(raw));
        const std::vector<Vec3f> samples = to_float(cloud);
        const SurfaceDistance d_raw = surface_distance(samples, raw), d_smooth = surface_distance(samples, smooth);
        EXPECT_LE(d_smooth.mean, d_raw.mean * 1.001);
        // Every vertex within its samples' neighbourhood: near a sample, at most half the mean spacing.
        const SampleSurface s(samples);
        double edge = 0;
        for (const Quad& q : smooth.quads) edge += (smooth.vertices[size_t(q[0])] - smooth.vertices[size_t(q[1])]).norm();
        edge /= double(smooth.quads.size());
        for (const Vec3& p : smooth.vertices) EXPECT_LT(s.nearest_distance(p), 0.5 * edge);
    }
}

TEST(Smoothing, PipelineVerticesStayInsideTheirLeafBoxes) {
    const std::vector<Vec3> cloud = noisy(cube_surface(20000), 0.003);
    Options o;
    o.leaf_size = 50;
    o.smooth_iterations = 8;
    LocalPoints local = prepare_points(view_of(cloud));
    Report r;
    const Mesh m = quad_mesh(view_of(cloud), o, ProgressFn(), r);
    // Leaf boxes in world coordinates: rebuild the same tree as the pipeline.
    const KdTree tree = build_kdtree(local.points, r.tiles);
    Mesh local_mesh = m;
    for (Vec3& p : local_mesh.vertices) p = (p - local.origin) / local.scale;
    const std::vector<Box3> boxes = sample_bounds(local.points, tree, local_mesh);
    for (size_t i = 0; i < tree.leaves.size(); ++i) {
        Box3 b = boxes[i];
        b.extend(b.min() - Vec3::Constant(1e-9)).extend(b.max() + Vec3::Constant(1e-9));
        EXPECT_TRUE(b.contains(local_mesh.vertices[i])) << i;
    }
}

TEST(Smoothing, IsDeterministic) {
    const std::vector<Vec3> cloud = noisy(sphere(8000), 0.01);
    Options o;
    o.smooth_iterations = 5;
    const Mesh a = run_pipeline(cloud, o), b = run_pipeline(cloud, o);
    EXPECT_EQ(a.vertices, b.vertices);
}
