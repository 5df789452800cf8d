// The whole pipeline: every SPEC guarantee on many clouds, resolution, report, progress, errors.
#include "pipeline.h"

#include "clouds.h"
#include "expect_mesh.h"
#include "exceptions.h"
#include "kdtree.h"
#include "mesh_check.h"

#include <gtest/gtest.h>

#include <cstring>
#include <set>
#include <string>

using namespace scanquad;
using namespace scanquad::test;

namespace {

Mesh run(const std::vector<Vec3>& cloud, const Options& o = {}, Report* report = nullptr) {
    Report r;
    Mesh m = quad_mesh(view_of(cloud), o, ProgressFn(), r);
    if (report) *report = r;
    return m;
}

Options faces(int64_t f) {
    Options o;
    o.target_faces = f;
    return o;
}

// SPEC "Guarantees for every input that does not raise", 1-5, and F = V - 2.
void expect_guarantees(const Mesh& m) {
    expect_closed(m);
    EXPECT_EQ(m.quads.size() + 2, m.vertices.size());
}

struct Cloud {
    std::string name;
    std::vector<Vec3> points;
};

std::vector<Cloud> clouds() {
    std::vector<Cloud> c = {
        {"sphere", sphere(20000)},
        {"small_sphere", sphere(300, 0.01, Vec3(1, 2, 3))},
        {"ellipsoid", ellipsoid(20000, Vec3(5, 2, 0.5))},
        {"cube", cube_surface(20000)},
        {"flat", flat_square(5000)},
        {"lopsided", lopsided_sphere(20000, 0.9)},
        {"noisy_0.1%", noisy(sphere(10000), 0.001 * 2 * std::sqrt(3.0))},
        {"noisy_0.5%", noisy(cube_surface(10000), 0.005 * 2 * std::sqrt(3.0))},
        {"eight", sphere(8)},
        {"nine", cube_surface(9)},
    };
    // The unit square with inverse-quadratic density in y.
    Rng rng(12);
    std::vector<Vec3> dense;
    for (int i = 0; i < 8000; ++i) {
        const double y = 1.0 / (1.0 + 20.0 * rng.uniform());  // density ~ 1 / y^2 on [1/21, 1]
        dense.emplace_back(rng.uniform(), y, 0.0);
    }
    c.push_back({"inverse_quadratic_square", dense});
    return c;
}

}  // namespace

TEST(Pipeline, EveryCloudMeetsEveryGuarantee) {
    for (const Cloud& c : clouds()) {
        for (int64_t leaf : {1, 10, 100}) {
            Options o;
            o.leaf_size = leaf;
            Report r;
            SCOPED_TRACE(testing::Message() << c.name << " leaf_size=" << leaf);
            const Mesh m = run(c.points, o, &r);
            expect_guarantees(m);
            EXPECT_EQ(r.points, int64_t(c.points.size()));
            EXPECT_EQ(r.faces, int64_t(m.quads.size()));
            EXPECT_EQ(r.vertices, int64_t(m.vertices.size()));
            EXPECT_EQ(r.leaves, 4 * r.tiles);
            EXPECT_EQ(r.vertices, r.leaves + r.fillup_split_vertices);
        }
    }
}

TEST(Pipeline, TargetFacesGivesTheNearestAchievableCount) {
    const auto cloud = ellipsoid(50000, Vec3(2, 1, 1));
    std::vector<int64_t> targets;
    for (int64_t f = 6; f <= 60; ++f) targets.push_back(f);
    for (int64_t f : {99, 100, 101, 255, 1000, 1001, 1002, 1003, 4097, 10000, 12345}) targets.push_back(f);
    for (int64_t f : targets) {
        Report r;
        SCOPED_TRACE(f);
        const Mesh m = run(cloud, faces(f), &r);
        expect_guarantees(m);
        EXPECT_EQ(int64_t(m.quads.size()), 4 * ((f + 2 + 2) / 4) - 2);
        EXPECT_EQ(r.fillup_split_vertices, 0);
        EXPECT_TRUE(r.warnings.empty());
    }
}

TEST(Pipeline, TooFewPointsForTheTargetWarnsAndUsesThemAll) {
    Report r;
    const Mesh m = run(sphere(100), faces(1000), &r);
    expect_guarantees(m);
    EXPECT_EQ(m.quads.size(), size_t(4 * 25 - 2));
    ASSERT_EQ(r.warnings.size(), 1u);
    EXPECT_NE(r.warnings[0].find("target_faces"), std::string::npos);
}

TEST(Pipeline, DeterministicByteForByte) {
    const auto cloud = noisy(lopsided_sphere(30000), 0.003);
    for (const Options& o : {Options{}, faces(777)}) {
        const Mesh a = run(cloud, o), b = run(cloud, o);
        ASSERT_EQ(a.vertices.size(), b.vertices.size());
        EXPECT_EQ(0, std::memcmp(a.vertices.data(), b.vertices.data(), a.vertices.size() * sizeof(Vec3)));
        EXPECT_EQ(a.quads, b.quads);
    }
}

TEST(Pipeline, OffsetAndScaleDoNotChangeTheMesh) {
    const auto cloud = ellipsoid(5000, Vec3(1, 0.7, 0.4));
    const Mesh ref = run(cloud, faces(502));
    for (auto [offset, scale] : {std::pair{1e7, 1.0}, {0.0, 1e-6}, {-3e6, 1e3}}) {
        std::vector<Vec3> q(cloud.size());
        for (size_t i = 0; i < q.size(); ++i) q[i] = Vec3(offset, -offset, 0.5 * offset) + scale * cloud[i];
        const Mesh m = run(q, faces(502));
        SCOPED_TRACE(testing::Message() << "offset=" << offset << " scale=" << scale);
        expect_guarantees(m);
        ASSERT_EQ(m.vertices.size(), ref.vertices.size()) << "same topology counts";
        ASSERT_EQ(m.quads.size(), ref.quads.size());
        // Near-identical geometry, relative to the object: every vertex, mapped back, lies next
        // to a vertex of the reference (the same one, unless float rounding reordered a tie).
        double worst = 0;
        for (const Vec3& p : m.vertices) {
            const Vec3 back = (p - Vec3(offset, -offset, 0.5 * offset)) / scale;
            double best = INFINITY;
            for (const Vec3& q : ref.vertices) best = std::min(best, (back - q).norm());
            worst = std::max(worst, best);
        }
        EXPECT_LE(worst, 1e-5);
    }
}

TEST(Pipeline, RectificationKeepsTheGuarantees) {
    for (int it : {1, 3, 10}) {
        Options o;
        o.rectify_iterations = it;
        expect_guarantees(run(cube_surface(8000), o));
        o.target_faces = 1234;
        expect_guarantees(run(noisy(sphere(8000), 0.01), o));
    }
}

// align="adaptive_regular": adaptive's frames with axis mode's reduction rules, so 30% more tiles
// are built and collapsed back to the same face count; without them (plain adaptive) none are.
TEST(Pipeline, RegularReductionBuildsExtraTilesInAdaptiveMode) {
    const auto cloud = noisy(ellipsoid(20000, Vec3(3, 1.5, 1)), 0.002);
    Options o = faces(1000);
    o.adaptive = true;
    o.reduce_singularities = true;
    o.subdivision_levels = 1;
    Report flow, regular;
    const Mesh a = run(cloud, o, &flow);
    o.regular_reduction = true;
    const Mesh b = run(cloud, o, &regular);
    expect_guarantees(a);
    expect_guarantees(b);
    EXPECT_EQ(a.quads.size(), b.quads.size());
    EXPECT_GE(double(regular.tiles), 1.25 * double(flow.tiles));
    EXPECT_GT(regular.singularity_collapses, flow.singularity_collapses);
    o.reduce_singularities = false;  // the rules are the reduction's: without it nothing changes
    const Mesh c = run(cloud, o);
    o.regular_reduction = false;
    const Mesh d = run(cloud, o);
    ASSERT_EQ(c.vertices.size(), d.vertices.size());
    EXPECT_EQ(0, std::memcmp(c.vertices.data(), d.vertices.data(), c.vertices.size() * sizeof(Vec3)));
    EXPECT_EQ(c.quads, d.quads);
}

TEST(Pipeline, ReportsStagesAndProgress) {
    const auto cloud = sphere(20000);
    std::vector<std::pair<std::string, double>> calls;
    Report r;
    const Mesh m = quad_mesh(view_of(cloud), Options{}, [&](const char* stage, double f) {
        calls.emplace_back(stage, f);
        return true;
    }, r);
    expect_guarantees(m);
    const std::set<std::string> known = {"input", "kdtree", "leaf_fit", "tiles", "orient_tiles", "interconnect", "fillup", "orient"};
    std::set<std::string> reached;
    for (size_t i = 0; i < calls.size(); ++i) {
        EXPECT_TRUE(known.count(calls[i].first)) << calls[i].first;
        EXPECT_GE(calls[i].second, 0.0);
        EXPECT_LE(calls[i].second, 1.0);
        if (i > 0 && calls[i - 1].first == calls[i].first) { EXPECT_GE(calls[i].second, calls[i - 1].second); }
        if (calls[i].second == 1.0) reached.insert(calls[i].first);
    }
    EXPECT_EQ(reached, known) << "every stage reaches 1.0";
    ASSERT_FALSE(r.seconds.empty());
    EXPECT_EQ(r.seconds.back().first, "total");
    double sum = 0;
    for (size_t i = 0; i + 1 < r.seconds.size(); ++i) {
        EXPECT_TRUE(known.count(r.seconds[i].first));
        EXPECT_GE(r.seconds[i].second, 0.0);
        sum += r.seconds[i].second;
    }
    EXPECT_NEAR(r.seconds.back().second, sum, 1e-9);
}

TEST(Pipeline, TheJoiningTriedAgainCountsEachStageOnce) {
    // Along the surface, 50 points each repeated 40 times link into too few pieces to join: the
    // joining is tried on the same tiles three times, then the paper's construction meshes the
    // samples. Each stage is reported once, with the time of every try (the surface graph's too).
    std::vector<Vec3> cloud;
    for (const Vec3& p : sphere(50))
        for (int k = 0; k < 40; ++k) cloud.push_back(p);
    Options o;
    o.target_faces = 200;
    o.surface_adjacency = true;
    Report r;
    const Mesh m = quad_mesh(view_of(cloud), o, ProgressFn(), r);
    expect_guarantees(m);
    EXPECT_GT(r.interconnect_pieces, 1);  // what sent it to the paper's construction
    std::set<std::string> names;
    double sum = 0;
    for (size_t i = 0; i + 1 < r.seconds.size(); ++i) {
        EXPECT_TRUE(names.insert(r.seconds[i].first).second) << r.seconds[i].first << " twice";
        sum += r.seconds[i].second;
    }
    EXPECT_TRUE(names.count("surface_graph"));
    EXPECT_EQ(r.seconds.back().first, "total");
    EXPECT_NEAR(r.seconds.back().second, sum, 1e-9);
}

TEST(Pipeline, CancelThrowsInEveryStage) {
    const auto cloud = sphere(5000);
    for (const std::string stop_at : {"input", "kdtree", "leaf_fit", "tiles", "orient_tiles", "interconnect", "fillup", "orient"}) {
        Report r;
        EXPECT_THROW(quad_mesh(view_of(cloud), Options{}, [&](const char* stage, double) { return stop_at != stage; }, r),
                     Cancelled)
            << stop_at;
    }
}

TEST(Pipeline, RejectsBadOptions) {
    const auto cloud = sphere(1000);
    auto rejects = [&](Options o) {
        Report r;
        EXPECT_THROW(quad_mesh(view_of(cloud), o, ProgressFn(), r), InvalidInput);
    };
    Options o;
    o.target_faces = 5;
    rejects(o);
    o.target_faces = -1;
    rejects(o);
    o = {};
    o.leaf_size = 0;
    rejects(o);
    o = {};
    o.rectify_iterations = -1;
    rejects(o);
    o = {};
    o.fill_weight_phi = 0.7;
    rejects(o);
    o = {};
    o.fill_weight_phi = -0.5;
    o.fill_weight_theta = 1.5;
    rejects(o);
    o = {};
    o.interconnect_lambda = 0.5;
    rejects(o);
}

TEST(Pipeline, RejectsBadClouds) {
    auto rejects = [](const std::vector<Vec3>& p) {
        Report r;
        EXPECT_THROW(quad_mesh(view_of(p), Options{}, ProgressFn(), r), InvalidInput);
    };
    rejects({});
    rejects(sphere(7));
    rejects(std::vector<Vec3>(100, Vec3(1, 1, 1)));
    rejects(segment(100, Vec3(0, 0, 0), Vec3(1, 1, 1)));
}

// Awkward clouds: duplicates, clusters, separate objects, handles, extreme aspect ratios.
TEST(Pipeline, AwkwardCloudsMeetEveryGuarantee) {
    std::vector<Cloud> awkward;
    {
        auto p = sphere(2000);  // most samples stacked on a few points
        for (size_t i = 0; i < p.size(); ++i)
            if (i % 10) p[i] = p[i % 7];
        awkward.push_back({"duplicates", p});
    }
    {
        auto a = sphere(3000), b = sphere(3000, 0.5, Vec3(5, 0, 0));
        a.insert(a.end(), b.begin(), b.end());
        awkward.push_back({"two_spheres", a});
    }
    {
        Mesh t = torus(64, 32);
        awkward.push_back({"torus", noisy(t.vertices, 0.001)});
    }
    awkward.push_back({"needle", ellipsoid(5000, Vec3(1000, 1, 1))});
    awkward.push_back({"pancake", ellipsoid(5000, Vec3(1, 1, 1e-4))});
    {
        auto p = cube_surface(4000);  // an axis-aligned grid: many equal coordinates
        for (auto& q : p) q = (q * 8).array().round() / 8;
        awkward.push_back({"grid_snapped", p});
    }
    awkward.push_back({"noise_ball", noisy(std::vector<Vec3>(3000, Vec3::Zero()), 1.0)});
    for (const Cloud& c : awkward)
        for (const Options& o : {Options{}, faces(6), faces(98), faces(1001)}) {
            SCOPED_TRACE(testing::Message() << c.name << " target_faces=" << o.target_faces);
            Report r;
            const Mesh m = run(c.points, o, &r);
            expect_guarantees(m);
        }
}

TEST(Pipeline, RandomCloudsMeetEveryGuarantee) {
    Rng rng(2024);
    for (int trial = 0; trial < 120; ++trial) {
        const int64_t n = 8 + int64_t(rng.uniform() * rng.uniform() * 6000);
        const int shape = int(rng.uniform() * 5);
        std::vector<Vec3> p;
        switch (shape) {
            case 0: p = sphere(n, 1, Vec3::Zero(), uint64_t(trial)); break;
            case 1: p = ellipsoid(n, Vec3(1 + 5 * rng.uniform(), 1, 0.1 + rng.uniform()), uint64_t(trial)); break;
            case 2: p = cube_surface(n, 1, uint64_t(trial)); break;
            case 3: p = lopsided_sphere(n, 0.5 + 0.49 * rng.uniform(), uint64_t(trial)); break;
            default: p = flat_square(n, uint64_t(trial)); break;
        }
        if (rng.uniform() < 0.5) p = noisy(p, 0.02 * rng.uniform(), uint64_t(trial));
        Options o;
        if (rng.uniform() < 0.5) o.target_faces = 6 + int64_t(rng.uniform() * double(n));
        else o.leaf_size = 1 + int64_t(rng.uniform() * 200);
        o.rectify_iterations = rng.uniform() < 0.3 ? 2 : 0;
        SCOPED_TRACE(testing::Message() << "trial " << trial << " n=" << n << " shape=" << shape
                                        << " target_faces=" << o.target_faces << " leaf_size=" << o.leaf_size);
        Report r;
        const Mesh m = run(p, o, &r);
        expect_guarantees(m);
        if (o.target_faces > 0 && 4 * tiles_for_target_faces(o.target_faces) <= n && r.fillup_split_vertices == 0) {
            EXPECT_EQ(int64_t(m.quads.size()), 4 * tiles_for_target_faces(o.target_faces) - 2);
        }
    }
}
