// Section 5.1 alignment nodes in the kd-tree (align="adaptive"), and the parallel build and leaf
// fit: identical results for every thread count, failures carried to the caller.
#include "kdtree.h"

#include "clouds.h"
#include "exceptions.h"
#include "leaf_fit.h"
#include "pipeline.h"
#include "principal_axes.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <atomic>
#include <cstring>
#include <thread>

using namespace scanquad;
using namespace scanquad::test;

namespace {

KdTreeOptions adaptive(int threads = 1, int depth = 8) {
    KdTreeOptions o;
    o.adaptive = true;
    o.align_depth = depth;
    o.threads = threads;
    return o;
}

int depth_of(const KdTree& t, int32_t id) {
    int d = 0;
    while (t.nodes[size_t(id)].parent >= 0) id = t.nodes[size_t(id)].parent, ++d;
    return d;
}

// The structure every adaptive tree has, with quantile splits along each node's own direction.
void expect_well_formed_adaptive(const KdTree& t, const std::vector<Vec3f>& pts, int64_t tiles) {
    ASSERT_EQ(t.nodes.size(), size_t(8 * tiles - 1));
    ASSERT_EQ(int64_t(t.tile_nodes.size()), tiles);
    ASSERT_EQ(int64_t(t.leaves.size()), 4 * tiles);
    ASSERT_FALSE(t.frames.empty());
    EXPECT_EQ(t.nodes[0].frame, 0);
    EXPECT_TRUE(is_alignment_node(t, 0));
    for (const auto& F : t.frames) {
        EXPECT_LT((F.transpose() * F - Eigen::Matrix3d::Identity()).norm(), 1e-6);
        EXPECT_NEAR(F.determinant(), 1.0, 1e-6);
    }
    for (size_t id = 0; id < t.nodes.size(); ++id) {
        const KdNode& n = t.nodes[id];
        ASSERT_GE(n.frame, 0);
        ASSERT_LT(n.frame, int32_t(t.frames.size()));
        if (n.child[0] < 0) continue;
        const KdNode& a = t.nodes[size_t(n.child[0])];
        const KdNode& b = t.nodes[size_t(n.child[1])];
        EXPECT_EQ(a.parent, int32_t(id));
        EXPECT_GT(n.child[0], int32_t(id));
        EXPECT_EQ(a.begin, n.begin);
        EXPECT_EQ(a.end, b.begin);
        EXPECT_EQ(b.end, n.end);
        // Frames only change at tile nodes and above; pair nodes and leaves share their tile's.
        if (n.tiles == 0) {
            EXPECT_EQ(a.frame, n.frame);
            EXPECT_EQ(b.frame, n.frame);
        }
        const Vec3f u = split_direction(t, int32_t(id)).cast<float>();
        EXPECT_NEAR(u.norm(), 1.0f, 1e-5f);
        float hi0 = -INFINITY, lo1 = INFINITY;
        for (int64_t i = a.begin; i < a.end; ++i) hi0 = std::max(hi0, pts[size_t(i)].dot(u));
        for (int64_t i = b.begin; i < b.end; ++i) lo1 = std::min(lo1, pts[size_t(i)].dot(u));
        EXPECT_LE(hi0, lo1 + 1e-5f) << "node " << id << " is not split at a quantile of its direction";
    }
    int64_t expect_begin = 0;
    for (int32_t leaf : t.leaves) {
        EXPECT_EQ(t.nodes[size_t(leaf)].begin, expect_begin);
        expect_begin = t.nodes[size_t(leaf)].end;
    }
    EXPECT_EQ(expect_begin, int64_t(pts.size()));
}

bool same_tree(const KdTree& a, const KdTree& b) {
    if (a.nodes.size() != b.nodes.size() || a.tile_nodes != b.tile_nodes || a.leaves != b.leaves ||
        a.frames.size() != b.frames.size())
        return false;
    for (size_t i = 0; i < a.nodes.size(); ++i) {
        const KdNode &x = a.nodes[i], &y = b.nodes[i];
        if (x.begin != y.begin || x.end != y.end || x.child[0] != y.child[0] || x.child[1] != y.child[1] ||
            x.parent != y.parent || x.tiles != y.tiles || x.axis != y.axis || x.frame != y.frame)
            return false;
    }
    for (size_t i = 0; i < a.frames.size(); ++i)
        if (a.frames[i] != b.frames[i]) return false;
    return true;
}

bool same_points(const std::vector<Vec3f>& a, const std::vector<Vec3f>& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(Vec3f)) == 0;
}

}  // namespace

TEST(KdTreeAdaptive, WellFormedOnManyClouds) {
    struct Case {
        const char* name;
        std::vector<Vec3> points;
    };
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.9, Vec3(1, 2, 3).normalized()).toRotationMatrix();
    std::vector<Case> cases = {
        {"sphere", sphere(3000)},
        {"ellipsoid", rotated(ellipsoid(3000, Vec3(3, 2, 1)), R)},
        {"cube", cube_surface(3000)},
        {"flat", rotated(flat_square(2000), R)},
        {"noisy", noisy(ellipsoid(3000, Vec3(3, 1, 1)), 0.05)},
        {"lopsided", lopsided_sphere(3000)},
    };
    for (auto& c : cases) {
        for (int64_t tiles : {2, 7, 16, 100}) {
            for (int depth : {0, 3, 16}) {
                std::vector<Vec3f> pts = to_float(c.points);
                const KdTree t = build_kdtree(pts, tiles, adaptive(1, depth));
                SCOPED_TRACE(testing::Message() << c.name << " tiles=" << tiles << " depth=" << depth);
                expect_well_formed_adaptive(t, pts, tiles);
                for (size_t id = 1; id < t.nodes.size(); ++id) {
                    if (!is_alignment_node(t, int32_t(id))) continue;
                    EXPECT_LE(depth_of(t, int32_t(id)), depth);
                    EXPECT_GE(t.nodes[id].tiles, 1);
                }
                if (depth == 0) {
                    EXPECT_EQ(t.frames.size(), 1u);
                }
            }
        }
    }
}

TEST(KdTreeAdaptive, RootSplitsAlongTheLongestPrincipalAxis) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.6, Vec3(1, -1, 2).normalized()).toRotationMatrix();
    std::vector<Vec3f> pts = to_float(rotated(ellipsoid(4000, Vec3(5, 2, 1)), R));
    const KdTree t = build_kdtree(pts, 16, adaptive());
    EXPECT_GT(std::abs(split_direction(t, 0).dot(R.col(0))), 0.999);
}

TEST(KdTreeAdaptive, RotatedCloudGivesTheRotatedTree) {
    const std::vector<Vec3> base = noisy(ellipsoid(6000, Vec3(3, 2, 1), 21), 0.01);
    std::vector<Vec3f> a = to_float(base);
    const KdTree ta = build_kdtree(a, 64, adaptive());
    const Eigen::Matrix3d R = Eigen::AngleAxisd(M_PI / 4, Vec3::UnitZ()).toRotationMatrix();
    std::vector<Vec3f> b = to_float(rotated(base, R));
    const KdTree tb = build_kdtree(b, 64, adaptive());
    EXPECT_LT((tb.frames[0] - R * ta.frames[0]).norm(), 1e-3);
    // Most leaves hold the same samples (rotated).
    int same = 0;
    for (size_t l = 0; l < ta.leaves.size(); ++l) {
        const KdNode& la = ta.nodes[size_t(ta.leaves[l])];
        const KdNode& lb = tb.nodes[size_t(tb.leaves[l])];
        Vec3 ca = Vec3::Zero(), cb = Vec3::Zero();
        for (int64_t i = la.begin; i < la.end; ++i) ca += a[size_t(i)].cast<double>();
        for (int64_t i = lb.begin; i < lb.end; ++i) cb += b[size_t(i)].cast<double>();
        ca /= double(la.end - la.begin);
        cb /= double(lb.end - lb.begin);
        same += (R * ca - cb).norm() < 1e-3;
    }
    EXPECT_GE(same, int(0.95 * double(ta.leaves.size())));
}

TEST(KdTreeAdaptive, SubsequentSplitsUseAnotherAxisOfTheTileFrame) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.9, Vec3(1, 2, 3).normalized()).toRotationMatrix();
    for (const auto& cloud : {rotated(flat_square(3000), R), rotated(ellipsoid(3000, Vec3(100, 1, 0.5)), R)}) {
        std::vector<Vec3f> pts = to_float(cloud);
        const KdTree t = build_kdtree(pts, 16, adaptive());
        for (int32_t tile : t.tile_nodes) {
            const KdNode& node = t.nodes[size_t(tile)];
            for (int k = 0; k < 2; ++k) {
                const KdNode& pair = t.nodes[size_t(node.child[k])];
                EXPECT_EQ(pair.frame, node.frame);
                EXPECT_NE(pair.axis, node.axis);
            }
        }
    }
}

TEST(KdTreeAdaptive, BentShapesGetAlignmentNodesBelowTheRoot) {
    // A U-shaped tube: its two legs point in other directions than the whole.
    std::vector<Vec3> p;
    Rng rng(17);
    for (int i = 0; i < 8000; ++i) {
        const double u = rng.uniform(0, M_PI), v = rng.uniform(0, 2 * M_PI);
        p.emplace_back((4 + 0.5 * std::cos(v)) * std::cos(u), (4 + 0.5 * std::cos(v)) * std::sin(u), 0.5 * std::sin(v));
    }
    std::vector<Vec3f> pts = to_float(p);
    const KdTree t = build_kdtree(pts, 64, adaptive());
    int aligned = 0;
    for (size_t id = 1; id < t.nodes.size(); ++id) aligned += is_alignment_node(t, int32_t(id));
    EXPECT_GE(aligned, 2);
    EXPECT_EQ(build_kdtree(pts, 64, adaptive(1, 0)).frames.size(), 1u);
}

TEST(KdTreeAdaptive, FramesFollowTheCentreLineOfABentTube) {
    // A half torus (bend radius 5 times the tube's): every tile node's frame should have an axis
    // on the centre line's tangent at the tile. Measured: 100% of the tiles within 10 degrees
    // with the feature axes (normal tensor), 79% with the samples' covariance alone.
    std::vector<Vec3> p;
    Rng rng(18);
    while (p.size() < 30000) {
        const double u = rng.uniform(0, M_PI), v = rng.uniform(0, 2 * M_PI);
        if (rng.uniform(0, 4.8) >= 4 + 0.8 * std::cos(v)) continue;  // uniform by area
        p.emplace_back((4 + 0.8 * std::cos(v)) * std::cos(u), (4 + 0.8 * std::cos(v)) * std::sin(u), 0.8 * std::sin(v));
    }
    auto share_following = [&](double feature_ratio) {
        std::vector<Vec3f> pts = to_float(p);
        KdTreeOptions o = adaptive();
        o.feature_ratio = feature_ratio;
        const KdTree t = build_kdtree(pts, 128, o);
        int good = 0;
        for (int32_t id : t.tile_nodes) {
            const KdNode& n = t.nodes[size_t(id)];
            Vec3 c = Vec3::Zero();
            for (int64_t i = n.begin; i < n.end; ++i) c += pts[size_t(i)].cast<double>();
            c /= double(n.end - n.begin);
            const double u = std::atan2(c.y(), c.x());
            const Vec3 tangent(-std::sin(u), std::cos(u), 0.0);
            const Eigen::Matrix3d F = frame_of(t, id);
            good += (F.transpose() * tangent).cwiseAbs().maxCoeff() >= std::cos(10.0 * M_PI / 180.0);
        }
        return double(good) / double(t.tile_nodes.size());
    };
    const double with_features = share_following(4.0);
    EXPECT_GE(with_features, 0.95);
    EXPECT_GE(with_features, share_following(0.0) + 0.1);
}

TEST(KdTreeThreads, ThreadCountDoesNotChangeTheTree) {
    for (const bool adapt : {false, true}) {
        for (int64_t tiles : {2, 3, 17, 64, 250}) {
            const std::vector<Vec3f> input = to_float(noisy(ellipsoid(5000, Vec3(3, 2, 1)), 0.01));
            std::vector<Vec3f> p1 = input;
            KdTreeOptions o = adaptive(1);
            o.adaptive = adapt;
            const KdTree t1 = build_kdtree(p1, tiles, o);
            for (int threads : {2, 3, 4, 0}) {
                std::vector<Vec3f> pn = input;
                o.threads = threads;
                const KdTree tn = build_kdtree(pn, tiles, o);
                SCOPED_TRACE(testing::Message() << "adaptive=" << adapt << " tiles=" << tiles << " threads=" << threads);
                EXPECT_TRUE(same_tree(t1, tn));
                EXPECT_TRUE(same_points(p1, pn));
                LeafFitStats s1, sn;
                const auto v1 = fit_leaves(p1, t1, s1, nullptr, 1);
                const auto vn = fit_leaves(pn, tn, sn, nullptr, threads);
                ASSERT_EQ(v1.size(), vn.size());
                EXPECT_EQ(std::memcmp(v1.data(), vn.data(), v1.size() * sizeof(Vec3)), 0);
                EXPECT_EQ(s1.plane_fallbacks, sn.plane_fallbacks);
                EXPECT_EQ(s1.clipped, sn.clipped);
            }
        }
    }
}

TEST(KdTreeThreads, AxisModeMatchesTheSingleThreadOverload) {
    const std::vector<Vec3f> input = to_float(cube_surface(4000));
    std::vector<Vec3f> a = input, b = input;
    const KdTree ta = build_kdtree(a, 100);
    KdTreeOptions o;
    o.threads = 2;
    const KdTree tb = build_kdtree(b, 100, o);
    EXPECT_TRUE(same_tree(ta, tb));
    EXPECT_TRUE(same_points(a, b));
    EXPECT_TRUE(ta.frames.empty());
    for (const KdNode& n : ta.nodes) EXPECT_EQ(n.frame, -1);
}

TEST(KdTreeThreads, ProgressOnTheCallingThreadOnlyAndCancelStopsEveryThread) {
    const std::vector<Vec3f> input = to_float(sphere(40000));
    const auto caller = std::this_thread::get_id();
    std::atomic<int> calls{0}, foreign{0};
    Progress watch([&](const char*, double) {
        ++calls;
        foreign += std::this_thread::get_id() != caller;
        return true;
    }, std::chrono::milliseconds(0));
    for (const bool adapt : {false, true}) {
        std::vector<Vec3f> p = input;
        KdTreeOptions o = adaptive(2);
        o.adaptive = adapt;
        build_kdtree(p, 2000, o, &watch);
        LeafFitStats s;
        KdTree t = build_kdtree(p, 2000, o);
        fit_leaves(p, t, s, &watch, 2);
    }
    EXPECT_GT(calls.load(), 0);
    EXPECT_EQ(foreign.load(), 0);
    for (int after : {0, 1, 5}) {
        std::atomic<int> n{0};
        Progress stop([&](const char*, double) { return n++ < after; }, std::chrono::milliseconds(0));
        std::vector<Vec3f> p = input;
        EXPECT_THROW(build_kdtree(p, 2000, adaptive(2), &stop), Cancelled) << after;
    }
    // The leaf fit reports at least once from the calling thread, however fast the workers are.
    Progress stop([](const char*, double) { return false; }, std::chrono::milliseconds(0));
    std::vector<Vec3f> q = input;
    const KdTree t = build_kdtree(q, 2000, adaptive(1));
    LeafFitStats s;
    EXPECT_THROW(fit_leaves(q, t, s, &stop, 2), Cancelled);
}

TEST(KdTreeThreads, ResolveThreads) {
    EXPECT_EQ(resolve_threads(1), 1);
    EXPECT_EQ(resolve_threads(3), 3);
    EXPECT_GE(resolve_threads(0), 1);
    EXPECT_EQ(resolve_threads(1000), 64);
}

TEST(LeafFitAdaptive, VerticesLieInTheirLeafsBoxInTheLeafsFrame) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.8, Vec3(2, 1, 3).normalized()).toRotationMatrix();
    for (const auto& cloud : {rotated(cube_surface(6000), R), rotated(flat_square(4000), R), noisy(sphere(5000), 0.02)}) {
        std::vector<Vec3f> pts = to_float(cloud);
        const KdTree t = build_kdtree(pts, 128, adaptive());
        LeafFitStats s;
        const auto v = fit_leaves(pts, t, s);
        for (size_t l = 0; l < t.leaves.size(); ++l) {
            const KdNode& leaf = t.nodes[size_t(t.leaves[l])];
            const Eigen::Matrix3d F = frame_of(t, t.leaves[l]);
            Vec3 lo = Vec3::Constant(INFINITY), hi = -lo;
            for (int64_t i = leaf.begin; i < leaf.end; ++i) {
                const Vec3 q = F.transpose() * pts[size_t(i)].cast<double>();
                lo = lo.cwiseMin(q);
                hi = hi.cwiseMax(q);
            }
            const Vec3 q = F.transpose() * v[l];
            EXPECT_TRUE(((q - lo).array() >= -1e-9).all() && ((hi - q).array() >= -1e-9).all()) << l;
        }
    }
}

TEST(LeafFitAdaptive, RotatedLeafGivesTheRotatedVertex) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(1.1, Vec3(1, 1, 0).normalized()).toRotationMatrix();
    const std::vector<Vec3> cap = [] {
        auto p = sphere(400, 2.0);
        std::vector<Vec3> out;
        for (auto& q : p)
            if (q.z() > 1.6) out.push_back(q);
        return out;
    }();
    const auto a = to_float(cap);
    const auto b = to_float(rotated(cap, R));
    const LeafVertex va = leaf_vertex(a.data(), int64_t(a.size()), Eigen::Matrix3d::Identity());
    const LeafVertex vb = leaf_vertex(b.data(), int64_t(b.size()), R);
    EXPECT_LT((R * va.position - vb.position).norm(), 1e-5);
    EXPECT_EQ(va.plane_fallback, vb.plane_fallback);
    EXPECT_EQ(va.clipped, vb.clipped);
    // The identity frame is the world-axes overload.
    const LeafVertex vw = leaf_vertex(a.data(), int64_t(a.size()));
    EXPECT_LT((vw.position - va.position).norm(), 1e-12);
}

TEST(PipelineThreads, SameMeshForEveryThreadCountInBothModes) {
    const std::vector<Vec3> cloud = noisy(ellipsoid(12000, Vec3(3, 2, 1)), 0.005);
    for (const bool adapt : {false, true}) {
        Mesh first;
        for (int threads : {1, 2, 0}) {
            Options o;
            o.adaptive = adapt;
            o.threads = threads;
            Report r;
            const Mesh m = quad_mesh(view_of(cloud), o, nullptr, r);
            if (threads == 1) {
                first = m;
                continue;
            }
            ASSERT_EQ(m.vertices.size(), first.vertices.size());
            ASSERT_EQ(m.quads.size(), first.quads.size());
            EXPECT_EQ(std::memcmp(m.vertices.data(), first.vertices.data(), m.vertices.size() * sizeof(Vec3)), 0);
            EXPECT_EQ(m.quads, first.quads);
        }
    }
}

TEST(PipelineThreads, RejectsBadOptions) {
    const std::vector<Vec3> cloud = sphere(500);
    Report r;
    Options o;
    o.threads = -1;
    EXPECT_THROW(quad_mesh(view_of(cloud), o, nullptr, r), InvalidInput);
    o.threads = 1;
    o.align_depth = 17;
    EXPECT_THROW(quad_mesh(view_of(cloud), o, nullptr, r), InvalidInput);
    o.align_depth = -1;
    EXPECT_THROW(quad_mesh(view_of(cloud), o, nullptr, r), InvalidInput);
}
