// Section 3.3: the quad of each tile node, by smallest perimeter; section 5.2: rectification.
#include "tiles.h"

#include "clouds.h"
#include "exceptions.h"
#include "leaf_fit.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

using namespace scanquad;
using namespace scanquad::test;

namespace {

double perimeter(const std::array<Vec3, 4>& p, const std::array<int, 4>& o) {
    double s = 0;
    for (int k = 0; k < 4; ++k) s += (p[size_t(o[size_t(k)])] - p[size_t(o[size_t((k + 1) % 4)])]).norm();
    return s;
}

double quad_perimeter(const std::vector<Vec3>& v, const Quad& q) {
    double s = 0;
    for (int k = 0; k < 4; ++k) s += (v[size_t(q[size_t(k)])] - v[size_t(q[size_t((k + 1) % 4)])]).norm();
    return s;
}

const std::array<std::array<int, 4>, 3> kOrders{{{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 1, 3, 2}}};

}  // namespace

TEST(Tiles, EachOfTheThreeOrdersCanBeTheSmallest) {
    // The corners of a 2 by 1 rectangle, A B C D around it.
    const Vec3 A(0, 0, 0), B(2, 0, 0), C(2, 1, 0), D(0, 1, 0);
    // Passed as (a, b, c, d), the rectangle is traced by the order expected.
    EXPECT_EQ(smallest_perimeter_order(A, B, C, D), (std::array<int, 4>{0, 1, 2, 3}));  // a b c d
    EXPECT_EQ(smallest_perimeter_order(A, C, B, D), (std::array<int, 4>{0, 2, 1, 3}));  // a c b d
    EXPECT_EQ(smallest_perimeter_order(A, B, D, C), (std::array<int, 4>{0, 1, 3, 2}));  // a b d c
    // The same, out of the plane and skewed.
    const Vec3 P(0, 0, 0), Q(1, 0.1, 0.3), R(1.2, 1, 0.2), S(0.1, 0.9, -0.2);
    EXPECT_EQ(smallest_perimeter_order(P, Q, R, S), (std::array<int, 4>{0, 1, 2, 3}));
    EXPECT_EQ(smallest_perimeter_order(P, R, Q, S), (std::array<int, 4>{0, 2, 1, 3}));
    EXPECT_EQ(smallest_perimeter_order(P, Q, S, R), (std::array<int, 4>{0, 1, 3, 2}));
}

TEST(Tiles, TiesKeepTheFirstOrder) {
    const Vec3 p(1, 1, 1);
    EXPECT_EQ(smallest_perimeter_order(p, p, p, p), (std::array<int, 4>{0, 1, 2, 3}));
    // A regular tetrahedron: all three orders have the same perimeter.
    const Vec3 a(1, 1, 1), b(1, -1, -1), c(-1, 1, -1), d(-1, -1, 1);
    EXPECT_EQ(smallest_perimeter_order(a, b, c, d), (std::array<int, 4>{0, 1, 2, 3}));
}

TEST(Tiles, ChosenOrderIsNeverLongerThanTheOthers) {
    Rng rng(21);
    for (int trial = 0; trial < 1000; ++trial) {
        std::array<Vec3, 4> p;
        for (auto& q : p) q = Vec3(rng.normal(), rng.normal(), rng.normal());
        const auto o = smallest_perimeter_order(p[0], p[1], p[2], p[3]);
        ASSERT_TRUE(std::find(kOrders.begin(), kOrders.end(), o) != kOrders.end());
        for (const auto& other : kOrders) EXPECT_LE(perimeter(p, o), perimeter(p, other) + 1e-12);
    }
}

TEST(Tiles, BuildTilesUsesEachTilesFourLeaves) {
    for (int64_t tiles : {2, 5, 64}) {
        std::vector<Vec3f> pts = to_float(ellipsoid(3000, Vec3(2, 1, 1)));
        const KdTree tree = build_kdtree(pts, tiles);
        LeafFitStats stats;
        const std::vector<Vec3> v = fit_leaves(pts, tree, stats);
        const std::vector<Quad> q = build_tiles(tree, v);
        ASSERT_EQ(int64_t(q.size()), tiles);
        for (size_t t = 0; t < q.size(); ++t) {
            Quad sorted = q[t];
            std::sort(sorted.begin(), sorted.end());
            const int32_t b = int32_t(4 * t);
            EXPECT_EQ(sorted, (Quad{b, b + 1, b + 2, b + 3}));
            for (const auto& o : kOrders) {
                const Quad alt{b + o[0], b + o[1], b + o[2], b + o[3]};
                EXPECT_LE(quad_perimeter(v, q[t]), quad_perimeter(v, alt) + 1e-12);
            }
        }
    }
}

TEST(Tiles, RectificationMovesTilesTowardsSquares) {
    // A skewed, uneven planar tile: diagonals of lengths 2 and 1 at 45 degrees.
    const Vec3 g(1, 2, 3);
    const Vec3 u = Vec3(1, 0, 0), w = Vec3(1, 1, 0).normalized();
    std::vector<Vec3> v = {g - 1.0 * u, g - 0.5 * w, g + 1.0 * u, g + 0.5 * w};
    const std::vector<Quad> tiles = {{0, 1, 2, 3}};
    auto angle = [&] { return std::acos(std::abs((v[2] - v[0]).normalized().dot((v[3] - v[1]).normalized()))); };
    double before = angle();
    for (int it = 1; it <= 8; ++it) {
        rectify_tiles(v, tiles, 1);
        const Vec3 centre = 0.25 * (v[0] + v[1] + v[2] + v[3]);
        EXPECT_LE((centre - g).norm(), 1e-12) << "the centre of gravity stays put";
        EXPECT_NEAR((v[2] - v[0]).norm(), 1.5, 1e-12) << "diagonals levelled to their mean";
        EXPECT_NEAR((v[3] - v[1]).norm(), 1.5, 1e-12);
        EXPECT_NEAR(((v[0] + v[2]) / 2 - g).norm(), 0.0, 1e-12) << "diagonals centred";
        EXPECT_NEAR(((v[1] + v[3]) / 2 - g).norm(), 0.0, 1e-12);
        const double now = angle();
        EXPECT_GT(now, before - 1e-12);
        EXPECT_LE(now, M_PI / 2 + 1e-12);
        before = now;
        for (const Vec3& p : v) EXPECT_NEAR(p.z(), 3.0, 1e-12) << "stays in its plane";
    }
    EXPECT_NEAR(before, M_PI / 2, 0.01);
}

TEST(Tiles, RectificationLeavesDegenerateTilesAlone) {
    std::vector<Vec3> v = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(2, 0, 0), Vec3(3, 0, 0)};  // parallel diagonals
    const auto before = v;
    rectify_tiles(v, {{0, 1, 2, 3}}, 5);
    EXPECT_EQ(v, before);
    std::vector<Vec3> same(4, Vec3(1, 1, 1));
    rectify_tiles(same, {{0, 1, 2, 3}}, 5);
    for (const Vec3& p : same) EXPECT_TRUE(p.allFinite());
    // Zero iterations: nothing moves.
    std::vector<Vec3> sq = {Vec3(0, 0, 0), Vec3(2, 0, 0), Vec3(2, 1, 0), Vec3(0, 3, 0)};
    const auto sq0 = sq;
    rectify_tiles(sq, {{0, 1, 2, 3}}, 0);
    EXPECT_EQ(sq, sq0);
}

namespace {

// Samples of a thin ellipsoid (40 : thin : thin / 2) turned obliquely: its tiles are oblique too.
std::vector<Vec3f> oblique_needle(double thin, int64_t n = 8000) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Vec3(2, -1, 1).normalized()).toRotationMatrix();
    std::vector<Vec3> p = sphere(n, 1.0, Vec3::Zero(), 5);
    for (Vec3& q : p) q = R * Vec3(40 * q.x(), thin * q.y(), 0.5 * thin * q.z());
    return to_float(p);
}

double mean_distance_to_samples(const std::vector<Vec3>& v, const std::vector<Vec3f>& samples) {
    double sum = 0.0;
    for (const Vec3& x : v) {
        double best = INFINITY;
        for (const Vec3f& s : samples) best = std::min(best, (s.cast<double>() - x).squaredNorm());
        sum += std::sqrt(best);
    }
    return sum / double(v.size());
}

}  // namespace

TEST(Tiles, FrameBoundsAreTheWorldBoxesInAxisMode) {
    std::vector<Vec3f> pts = to_float(ellipsoid(3000, Vec3(3, 2, 1)));
    const KdTree tree = build_kdtree(pts, 32);
    std::vector<Eigen::Matrix3d> frames(3, Eigen::Matrix3d::Identity());
    const auto boxes = tile_frame_bounds(pts, tree, frames);
    EXPECT_TRUE(frames.empty());
    const auto world = tile_bounds(pts, tree);
    ASSERT_EQ(boxes.size(), world.size());
    for (size_t t = 0; t < boxes.size(); ++t) {
        EXPECT_EQ(boxes[t].min(), world[t].min());
        EXPECT_EQ(boxes[t].max(), world[t].max());
    }
    // So rectification is the same, to the bit, with or without the (empty) frames.
    LeafFitStats stats;
    std::vector<Vec3> a = fit_leaves(pts, tree, stats), b = a;
    const std::vector<Quad> q = build_tiles(tree, a);
    rectify_tiles(a, q, 3, &world);
    rectify_tiles(b, q, 3, &boxes, &frames);
    EXPECT_EQ(a, b);
}

TEST(Tiles, AdaptiveTilesStayInTheirSamplesBoxAlongTheirOwnAxes) {
    // An oblique needle in adaptive mode: the world box of an oblique tile is far larger than the
    // tile, so squaring it would pull its corners off the samples; its box in its own frame does
    // not let it. Measured (16 tiles): mean vertex-to-sample distance 0.068 unrectified, 0.53 with
    // world boxes, 0.12 with frame boxes.
    std::vector<Vec3f> pts = oblique_needle(0.2);
    const std::vector<Vec3f> samples = pts;
    KdTreeOptions o;
    o.adaptive = true;
    const KdTree tree = build_kdtree(pts, 16, o);
    std::vector<Eigen::Matrix3d> frames;
    const auto boxes = tile_frame_bounds(pts, tree, frames);
    ASSERT_EQ(frames.size(), tree.tile_nodes.size());
    for (size_t t = 0; t < boxes.size(); ++t) {
        EXPECT_EQ(frames[t], frame_of(tree, tree.tile_nodes[t]));
        const KdNode& n = tree.nodes[size_t(tree.tile_nodes[t])];
        for (int64_t i = n.begin; i < n.end; ++i)
            EXPECT_LT(boxes[t].exteriorDistance(Vec3(frames[t].transpose() * pts[size_t(i)].cast<double>())), 1e-9);
    }
    LeafFitStats stats;
    const std::vector<Vec3> fitted = fit_leaves(pts, tree, stats);
    const std::vector<Quad> q = build_tiles(tree, fitted);
    std::vector<Vec3> framed = fitted, world = fitted;
    rectify_tiles(framed, q, 3, &boxes, &frames);
    const auto world_boxes = tile_bounds(pts, tree);
    rectify_tiles(world, q, 3, &world_boxes);
    for (size_t t = 0; t < q.size(); ++t)
        for (int32_t v : q[t]) EXPECT_LT(boxes[t].exteriorDistance(Vec3(frames[t].transpose() * framed[size_t(v)])), 1e-9);
    EXPECT_LT(mean_distance_to_samples(framed, samples), 0.5 * mean_distance_to_samples(world, samples));
    // Frames must match the tiles one to one.
    std::vector<Eigen::Matrix3d> too_few(frames.begin(), frames.end() - 1);
    EXPECT_THROW(rectify_tiles(framed, q, 1, &boxes, &too_few), InvalidInput);
}

// A thin part far below its alignment node: the frame box of a tile along a 1000:1:1 needle is
// loose across it (its frame comes from an alignment node above, and slightly off a tile many
// radii long it spans far across), so squaring pulls corners off the needle; the tile's box in
// its samples' own principal frame (tile_principal_boxes) does not let it. Measured: unrectified
// 1.97 radii off the axis at most (the leaf vertices, in their leaves' frame boxes), 4.59
// rectified with the frame boxes alone, 1.92 with the principal boxes too.
TEST(Tiles, PrincipalBoxesKeepRectifiedCornersOnAThinPart) {
    std::vector<Vec3f> pts = to_float(ellipsoid(4000, Vec3(1000, 1, 1), 1));
    KdTreeOptions o;
    o.adaptive = true;
    const KdTree tree = build_kdtree(pts, 16, o);
    std::vector<Eigen::Matrix3d> frames;
    const auto boxes = tile_frame_bounds(pts, tree, frames);
    const auto principal = tile_principal_boxes(pts, tree);
    ASSERT_EQ(principal.size(), tree.tile_nodes.size());
    LeafFitStats stats;
    const std::vector<Vec3> fitted = fit_leaves(pts, tree, stats);
    const std::vector<Quad> q = build_tiles(tree, fitted);
    std::vector<Vec3> framed = fitted, bounded = fitted;
    rectify_tiles(framed, q, 3, &boxes, &frames);
    rectify_tiles(bounded, q, 3, &boxes, &frames, &principal);
    const auto off_axis = [](const std::vector<Vec3>& v) {
        double most = 0.0;
        for (const Vec3& p : v) most = std::max(most, std::hypot(p.y(), p.z()));
        return most;
    };
    const double before = off_axis(fitted), loose = off_axis(framed), tight = off_axis(bounded);
    EXPECT_LE(tight, std::max(1.6, before)) << before << " " << loose;
    EXPECT_GT(loose, 2.0 * tight) << before;
    for (size_t t = 0; t < q.size(); ++t)
        for (int32_t v : q[t]) EXPECT_LT(principal[t].box.exteriorDistance(principal[t].local(bounded[size_t(v)])), 1e-9);
    // Boxes must match the tiles one to one.
    std::vector<PrincipalBox> too_few(principal.begin(), principal.end() - 1);
    EXPECT_THROW(rectify_tiles(bounded, q, 1, &boxes, &frames, &too_few), InvalidInput);
}

// The box is the samples' own: tight across a thin slab at any angle, and clamping moves only
// points outside it.
TEST(PrincipalBox, IsTightAcrossAnObliqueSlab) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.9, Vec3(1, 2, 3).normalized()).toRotationMatrix();
    std::vector<Vec3> p = flat_square(2000);  // [-1, 1]^2 in z = 0
    for (Vec3& x : p) x = R * Vec3(10 * x.x(), 4 * x.y(), 0.0) + Vec3(5, -3, 2);  // 20 by 8
    const PrincipalBox b = principal_box(int64_t(p.size()), [&](int64_t i) { return p[size_t(i)]; });
    const Vec3 n = R.col(2);
    const Vec3 centre = b.centre;
    EXPECT_TRUE(b.contains(centre));
    EXPECT_FALSE(b.contains(centre + 0.01 * n));  // the slab has no thickness
    EXPECT_NEAR((b.clamp(centre + 0.5 * n) - centre).norm(), 0.0, 1e-9);
    const Vec3 inside = p[7];
    EXPECT_EQ(b.clamp(inside), inside);  // bit for bit
    PrincipalBox grown = b;
    grown.grow(0.0, 0.1 * b.middle_size());
    EXPECT_NEAR(b.middle_size(), 8.0, 0.5);  // its principal axes are near its sides
    EXPECT_TRUE(grown.contains(centre + 0.75 * n));
    EXPECT_FALSE(grown.contains(centre + 0.9 * n));
    const PrincipalBox none = principal_box(0, [&](int64_t i) { return p[size_t(i)]; });
    EXPECT_TRUE(none.contains(Vec3(1e9, 0, 0)));
    EXPECT_EQ(none.clamp(Vec3(1, 2, 3)), Vec3(1, 2, 3));
}
