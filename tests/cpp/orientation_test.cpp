// Tile orientation before interconnection: tiles turned at random come back facing outward on
// smooth surfaces, across creases and across a sheet thinner than the tile spacing.
#include "orientation.h"
#include "kdtree.h"
#include "leaf_fit.h"
#include "tiles.h"

#include "clouds.h"
#include "expect_mesh.h"

#include <gtest/gtest.h>

using namespace scanquad;
using namespace scanquad::test;

namespace {

struct Tiles {
    std::vector<Vec3> vertices;
    std::vector<Quad> quads;
    std::vector<Vec3> outward;  // per tile
};

// One small square per (centre, outward normal), counter-clockwise about the normal, then turned
// over at random (half of them, seeded).
Tiles make_tiles(const std::vector<std::pair<Vec3, Vec3>>& frames, double side, uint64_t seed) {
    Tiles t;
    Rng rng(seed);
    for (const auto& [c, n] : frames) {
        const Vec3 u = (std::abs(n.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY()).cross(n).normalized();
        const Vec3 v = n.cross(u);
        const int32_t base = int32_t(t.vertices.size());
        for (const Vec3& corner : {Vec3(-u - v), Vec3(u - v), Vec3(u + v), Vec3(v - u)})
            t.vertices.push_back(c + 0.5 * side * corner);
        Quad q{base, base + 1, base + 2, base + 3};
        if (rng.uniform() < 0.5) std::swap(q[1], q[3]);
        t.quads.push_back(q);
        t.outward.push_back(n);
    }
    return t;
}

int64_t facing_inward(const Tiles& t) {
    int64_t n = 0;
    for (size_t i = 0; i < t.quads.size(); ++i) {
        const Quad& q = t.quads[i];
        const Vec3 m = (t.vertices[size_t(q[2])] - t.vertices[size_t(q[0])])
                           .cross(t.vertices[size_t(q[3])] - t.vertices[size_t(q[1])]);
        n += m.dot(t.outward[i]) <= 0.0;
    }
    return n;
}

// Tile centres on the surface of the box [0, a] x [0, b] x [0, c], spacing about `step`.
std::vector<std::pair<Vec3, Vec3>> box_frames(const Vec3& size, double step) {
    std::vector<std::pair<Vec3, Vec3>> f;
    for (int axis = 0; axis < 3; ++axis) {
        const int i = (axis + 1) % 3, j = (axis + 2) % 3;
        const int ni = std::max(1, int(size[i] / step)), nj = std::max(1, int(size[j] / step));
        for (int side = 0; side < 2; ++side)
            for (int a = 0; a < ni; ++a)
                for (int b = 0; b < nj; ++b) {
                    Vec3 c;
                    c[axis] = side ? size[axis] : 0.0;
                    c[i] = (a + 0.5) * size[i] / ni;
                    c[j] = (b + 0.5) * size[j] / nj;
                    Vec3 n = Vec3::Zero();
                    n[axis] = side ? 1.0 : -1.0;
                    f.push_back({c, n});
                }
    }
    return f;
}

}  // namespace

TEST(Orientation, SphereTilesFaceOutward) {
    std::vector<std::pair<Vec3, Vec3>> f;
    for (const Vec3& p : sphere(800, 1.0, Vec3::Zero(), 7)) f.push_back({p, p});
    Tiles t = make_tiles(f, 0.05, 3);
    ASSERT_GT(facing_inward(t), 300);
    const int64_t reversed = orient_tiles(t.vertices, t.quads);
    EXPECT_GT(reversed, 300);
    EXPECT_EQ(facing_inward(t), 0);
}

TEST(Orientation, CubeCreasesDoNotTurnASide) {
    Tiles t = make_tiles(box_frames(Vec3(1, 1, 1), 0.1), 0.05, 5);
    orient_tiles(t.vertices, t.quads);
    EXPECT_EQ(facing_inward(t), 0);
}

TEST(Orientation, SheetThinnerThanTheTileSpacing) {
    // A slab 0.04 thick with tiles every 0.1: each tile's nearest tiles include the other side's.
    Tiles t = make_tiles(box_frames(Vec3(1, 1, 0.04), 0.1), 0.05, 9);
    orient_tiles(t.vertices, t.quads);
    EXPECT_EQ(facing_inward(t), 0);
}

TEST(Orientation, SeparatePiecesEachFaceOutward) {
    std::vector<std::pair<Vec3, Vec3>> f;
    for (const Vec3& p : sphere(300, 1.0, Vec3::Zero(), 11)) f.push_back({p, p});
    for (const Vec3& p : sphere(300, 1.0, Vec3(10, 0, 0), 12)) f.push_back({p, (p - Vec3(10, 0, 0))});
    Tiles t = make_tiles(f, 0.08, 13);
    orient_tiles(t.vertices, t.quads);
    EXPECT_EQ(facing_inward(t), 0);
}

TEST(Orientation, Deterministic) {
    std::vector<std::pair<Vec3, Vec3>> f;
    for (const Vec3& p : sphere(500, 1.0, Vec3::Zero(), 17)) f.push_back({p, p});
    Tiles a = make_tiles(f, 0.05, 19), b = a;
    orient_tiles(a.vertices, a.quads);
    orient_tiles(b.vertices, b.quads);
    EXPECT_EQ(a.quads, b.quads);
}

TEST(Orientation, TooFewTilesAndDegenerateTiles) {
    std::vector<Vec3> v(8, Vec3::Zero());
    std::vector<Quad> one{{0, 1, 2, 3}};
    EXPECT_EQ(orient_tiles(v, one), 0);
    std::vector<Quad> two{{0, 1, 2, 3}, {4, 5, 6, 7}};  // zero normals: nothing to decide, nothing breaks
    const std::vector<Quad> before = two;
    orient_tiles(v, two);
    EXPECT_EQ(two.size(), before.size());
}

namespace {

// Samples on the surface of the box [0, size]: each face gets samples in proportion to its area.
std::vector<Vec3f> box_samples(const Vec3& size, int64_t n, uint64_t seed) {
    Rng rng(seed);
    const double areas[3] = {size.y() * size.z(), size.x() * size.z(), size.x() * size.y()};
    const double total = 2.0 * (areas[0] + areas[1] + areas[2]);
    std::vector<Vec3f> p;
    for (int64_t i = 0; i < n; ++i) {
        double pick = rng.uniform() * total;
        int axis = 0, side = 0;
        for (int k = 0; k < 6; ++k) {
            if (pick < areas[k / 2]) {
                axis = k / 2, side = k % 2;
                break;
            }
            pick -= areas[k / 2];
        }
        Vec3 q(rng.uniform(0, size.x()), rng.uniform(0, size.y()), rng.uniform(0, size.z()));
        q[axis] = side ? size[axis] : 0.0;
        p.push_back(q.cast<float>());
    }
    return p;
}

}  // namespace

TEST(Orientation, SamplesOrientTheTilesOfAThinPlate) {
    // A plate as thick as a tile is wide: each tile's nearest tiles include the other side's.
    const Vec3 size(1.0, 1.0, 0.12);
    std::vector<Vec3f> points = box_samples(size, 60000, 31);
    const KdTree tree = build_kdtree(points, 120);
    LeafFitStats stats;
    const std::vector<Vec3> vertices = fit_leaves(points, tree, stats);
    std::vector<Quad> tiles = build_tiles(tree, vertices);
    orient_tiles(points, tree, vertices, tiles);
    int64_t inward = 0, decided = 0;
    for (const Quad& q : tiles) {
        const Vec3 c = 0.25 * (vertices[size_t(q[0])] + vertices[size_t(q[1])] + vertices[size_t(q[2])] + vertices[size_t(q[3])]);
        const Vec3 n = (vertices[size_t(q[2])] - vertices[size_t(q[0])]).cross(vertices[size_t(q[3])] - vertices[size_t(q[1])]);
        const bool top = c.z() > size.z() - 0.01, bottom = c.z() < 0.01;
        if (std::abs(n.normalized().z()) < 0.9 || !(top || bottom)) continue;  // sides and corners
        ++decided;
        inward += top != (n.z() > 0.0);
    }
    EXPECT_GT(decided, 60);
    EXPECT_EQ(inward, 0);
}
