// Self-intersections: exact counts on hand-made meshes, every decision written in
// self_intersection.h, the predicates where floating point alone gets the sign wrong, and a
// crumpled mesh counted against a brute force over all its face pairs.
#include "self_intersection.h"

#include "clouds.h"
#include "exceptions.h"
#include "mesh_check.h"
#include "predicates.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

using namespace scanquad;
using namespace scanquad::test;

namespace {

SelfIntersections listed(const Mesh& m, int threads = 1) {
    SelfIntersectionOptions o;
    o.list_pairs = true;
    o.threads = threads;
    return count_self_intersections(m, o);
}

//! Triangles, each over its own three vertices (so that no two share a vertex).
struct Soup {
    std::vector<Vec3> v;
    std::vector<Triangle> t;
    Soup& add(const Vec3& a, const Vec3& b, const Vec3& c) {
        const int32_t i = int32_t(v.size());
        v.insert(v.end(), {a, b, c});
        t.push_back({i, i + 1, i + 2});
        return *this;
    }
    int64_t count() const {
        return count_self_intersections(v.data(), int64_t(v.size()), t.data(), int64_t(t.size())).count;
    }
};

int64_t pair_count(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d, const Vec3& e, const Vec3& f) {
    return Soup().add(a, b, c).add(d, e, f).count();
}

// The quad of `m` whose corners all satisfy `inside`.
int32_t find_quad(const Mesh& m, const std::function<bool(const Vec3&)>& inside) {
    for (size_t f = 0; f < m.quads.size(); ++f)
        if (std::all_of(m.quads[f].begin(), m.quads[f].end(), [&](int32_t v) { return inside(m.vertices[size_t(v)]); }))
            return int32_t(f);
    return -1;
}

// A coordinate of 24 significant bits, of either sign, from 2^-20 to 2^20 in magnitude: the
// differences of such numbers are rounded, their sums often exact.
double coordinate(Rng& rng) {
    const double m = std::ldexp(std::floor(rng.uniform(1.0, 2.0) * 0x1p23), -23);
    return (rng.uniform() < 0.5 ? -1 : 1) * std::ldexp(m, int(std::floor(rng.uniform(-20, 20))));
}

double rounded_to_24_bits(double x) {
    return x == 0.0 ? 0.0 : std::ldexp(std::round(std::ldexp(x, 23 - std::ilogb(x))), std::ilogb(x) - 23);
}

// (x, y, x + y) exactly on the plane z = x + y, for y rounded to 24 bits and x a `coordinate`,
// or `near_x` rounded to 24 bits and moved by a few of their units when that is given; false
// when no sum came out exact.
bool on_plane(Rng& rng, double y, Vec3& out, double near_x = 0.0) {
    y = rounded_to_24_bits(y);
    for (int attempt = 0; attempt < 100; ++attempt) {
        double x = coordinate(rng);
        if (near_x != 0.0) x = rounded_to_24_bits(near_x * (1.0 + 0x1p-22 * rng.uniform(-1, 1)));
        const double z = x + y, bv = z - x;
        if ((x - (z - bv)) + (y - bv) == 0.0) {
            out = Vec3(x, y, z);
            return true;
        }
    }
    return false;
}

Vec3 nudged(Vec3 p, double towards) { return Vec3(p.x(), p.y(), std::nextafter(p.z(), towards)); }

}  // namespace

TEST(SelfIntersection, OneBladeThroughOneFaceIsCaughtAndNamed) {
    Mesh m = cube_grid(4);
    ASSERT_EQ(count_self_intersections(m).count, 0);
    // A small upright quad through the middle of the top face over [0, 0.5]^2, crossing that
    // face's 0-2 diagonal (so both of its triangles): one pair all the same.
    const int32_t face = find_quad(m, [](const Vec3& p) { return p.z() == 1.0 && p.x() >= 0 && p.x() <= 0.5 && p.y() >= 0 && p.y() <= 0.5; });
    ASSERT_GE(face, 0);
    const int32_t base = int32_t(m.vertices.size()), blade = int32_t(m.quads.size());
    m.vertices.insert(m.vertices.end(), {{0.2, 0.25, 0.9}, {0.3, 0.25, 0.9}, {0.3, 0.25, 1.1}, {0.2, 0.25, 1.1}});
    m.quads.push_back({base, base + 1, base + 2, base + 3});
    const SelfIntersections s = listed(m);
    EXPECT_EQ(s.count, 1);
    ASSERT_EQ(s.pairs.size(), 1u);
    EXPECT_EQ(s.pairs[0], (FacePair{face, blade}));

    const FaceIntersectionIndex index(m.vertices.data(), int64_t(m.vertices.size()), m.quads.data(), int64_t(m.quads.size()));
    std::vector<int32_t> hits;
    index.intersecting_faces(blade, hits);
    EXPECT_EQ(hits, std::vector<int32_t>{face});
    index.intersecting_faces(face, hits);
    EXPECT_EQ(hits, std::vector<int32_t>{blade});
    EXPECT_TRUE(index.intersects_any(face));
    EXPECT_TRUE(index.intersects_any(blade));
    EXPECT_FALSE(index.intersects_any(0));
}

TEST(SelfIntersection, ClosedCleanMeshesHaveNone) {
    for (const Mesh& m : {cube_grid(12), cube_grid(12, true), torus(48, 16)}) {
        ASSERT_TRUE(check_mesh(m).watertight);
        EXPECT_EQ(count_self_intersections(m).count, 0);
        // The same surfaces as triangles, quads split along their other diagonal.
        std::vector<Triangle> tris;
        for (const Quad& q : m.quads) {
            tris.push_back({q[0], q[1], q[3]});
            tris.push_back({q[1], q[2], q[3]});
        }
        EXPECT_EQ(count_self_intersections(m.vertices.data(), int64_t(m.vertices.size()), tris.data(), int64_t(tris.size())).count, 0);
    }
}

TEST(SelfIntersection, FacesSharingAVertexNeverCount) {
    // Two quads in one plane that overlap over most of their area.
    Mesh m;
    m.vertices = {{0, 0, 0}, {2, 0, 0}, {2, 2, 0}, {0, 2, 0}, {2, 1, 0}, {1, 3, 0}, {-1, 2, 0}};
    m.quads = {{0, 1, 2, 3}, {0, 4, 5, 6}};
    EXPECT_EQ(count_self_intersections(m).count, 0);
    // The same with the shared corner given twice: now the faces share no vertex.
    m.vertices.push_back({0, 0, 0});
    m.quads[1][0] = 7;
    EXPECT_EQ(count_self_intersections(m).count, 1);
    // A vertex pushed through the far side of a cube grid: its own faces cross their neighbours'
    // (sharing the vertex, not counted) and the opposite side's (counted).
    Mesh c = cube_grid(4);
    const int32_t top = find_quad(c, [](const Vec3& p) { return p.z() == 1.0; });
    const int32_t v = c.quads[size_t(top)][0];
    const Vec3 before = c.vertices[size_t(v)];
    c.vertices[size_t(v)].z() = -1.5;
    const SelfIntersections s = listed(c);
    EXPECT_GT(s.count, 0);
    for (const FacePair& p : s.pairs) {
        const bool a = std::count(c.quads[size_t(p[0])].begin(), c.quads[size_t(p[0])].end(), v) > 0;
        const bool b = std::count(c.quads[size_t(p[1])].begin(), c.quads[size_t(p[1])].end(), v) > 0;
        EXPECT_NE(a, b) << "pair " << p[0] << " " << p[1] << ": exactly one face holds the moved vertex";
        EXPECT_LT(c.vertices[size_t(c.quads[size_t(a ? p[1] : p[0])][0])].z(), before.z()) << "the other face is below";
    }
}

TEST(SelfIntersection, CoplanarOverlapCounts) {
    // In the tilted plane x + 3y = 4z (integer points: exact), then in z = 0.
    const Vec3 a(0, 0, 0), b(4, 0, 1), c(0, 4, 3);
    auto tilted = [](double x, double y) { return Vec3(x, y, (x + 3 * y) / 4); };
    EXPECT_EQ(pair_count(a, b, c, tilted(1, 1), tilted(5, 1), tilted(1, 5)), 1);           // edges cross
    EXPECT_EQ(pair_count(a, b, c, tilted(0.5, 0.5), tilted(1.5, 0.5), tilted(0.5, 1.5)), 1);  // inside
    EXPECT_EQ(pair_count(tilted(0.5, 0.5), tilted(1.5, 0.5), tilted(0.5, 1.5), a, b, c), 1);  // holds
    EXPECT_EQ(pair_count(a, b, c, tilted(3, 3), tilted(5, 3), tilted(3, 5)), 0);  // boxes meet, triangles do not
    EXPECT_EQ(pair_count({0, 0, 0}, {4, 0, 0}, {0, 4, 0}, {1, 1, 0}, {5, 1, 0}, {1, 5, 0}), 1);
    EXPECT_EQ(pair_count({0, 0, 0}, {4, 0, 0}, {0, 4, 0}, {2, 2, 0}, {5, 2, 0}, {2, 5, 0}), 1);  // a corner on an edge
    EXPECT_EQ(pair_count({0, 0, 0}, {4, 0, 0}, {0, 4, 0}, {2.5, 2, 0}, {5, 2, 0}, {2.5, 5, 0}), 0);
}

TEST(SelfIntersection, TouchingCountsAndOneUlpApartDoesNot) {
    // A corner on the inside of a face: (1, 1, 1) lies on the plane x + 3y = 4z of a, b, c.
    const Vec3 a(0, 0, 0), b(4, 0, 1), c(0, 4, 3);
    auto corner_at = [&](double z) {
        const Vec3 p(1, 1, z);
        return pair_count(a, b, c, p, p + Vec3(1, 0, 2), p + Vec3(0, 1, 2));  // the rest above the plane
    };
    EXPECT_EQ(corner_at(1.0), 1);
    EXPECT_EQ(corner_at(std::nextafter(1.0, 2.0)), 0);
    EXPECT_EQ(corner_at(std::nextafter(1.0, 0.0)), 1);
    // An edge that touches an edge at one point: the upright triangle in the plane x = y meets
    // the hypotenuse x + y = 2 of the flat one at (1, 1, 0) only; moved by 2^-51 along x it
    // misses it or crosses it.
    auto edge_at = [&](double dx) {
        return pair_count({0, 0, 0}, {2, 0, 0}, {0, 2, 0}, {2 + dx, 2, -1}, {dx, 0, 1}, {2 + dx, 2, 1});
    };
    EXPECT_EQ(edge_at(0.0), 1);
    EXPECT_EQ(edge_at(0x1p-51), 0);
    EXPECT_EQ(edge_at(-0x1p-51), 1);
    // An edge lying along a piece of another face's edge, the faces at right angles.
    EXPECT_EQ(pair_count({0, 0, 0}, {2, 0, 0}, {0, 2, 0}, {0.5, 0, 0}, {1.5, 0, 0}, {1, 0, 1}), 1);
    EXPECT_EQ(pair_count({0, 0, 0}, {2, 0, 0}, {0, 2, 0}, {0.5, 0x1p-60, 0}, {1.5, 0x1p-60, 0}, {1, 0x1p-60, 1}), 1);
    EXPECT_EQ(pair_count({0, 0, 0}, {2, 0, 0}, {0, 2, 0}, {0.5, -0x1p-60, 0}, {1.5, -0x1p-60, 0}, {1, -0x1p-60, 1}), 0);
}

TEST(SelfIntersection, TouchingIsDecidedExactlyAtAnyScale) {
    // A corner exactly on a face of the plane z = x + y (coordinates over twelve orders of
    // magnitude), the rest of its triangle above: touching, and one ulp up or down decides.
    Rng rng(9);
    int tried = 0;
    for (int trial = 0; trial < 1000; ++trial) {
        Vec3 a, b, c, p;
        if (!on_plane(rng, coordinate(rng), a) || !on_plane(rng, coordinate(rng), b) || !on_plane(rng, coordinate(rng), c)) continue;
        if ((b - a).cross(c - a).z() == 0.0) continue;  // a line seen from above: no face
        const Vec3 inside = 0.4 * a + 0.35 * b + 0.25 * c;
        if (!on_plane(rng, inside.y(), p, inside.x())) continue;
        const int turn = orient2d(a, b, c, 0, 1);  // p strictly inside, seen from above
        if (orient2d(a, b, p, 0, 1) != turn || orient2d(b, c, p, 0, 1) != turn || orient2d(c, a, p, 0, 1) != turn) continue;
        ++tried;
        const double h = 1e3 * (p.cwiseAbs().maxCoeff() + 1);  // far above the plane
        auto touching = [&](const Vec3& q) { return pair_count(a, b, c, q, q + Vec3(1, 0, h), q + Vec3(0, 1, h)); };
        ASSERT_EQ(touching(p), 1) << "trial " << trial;
        ASSERT_EQ(touching(nudged(p, 1e300)), 0) << "trial " << trial;
        ASSERT_EQ(touching(nudged(p, -1e300)), 1) << "trial " << trial;
    }
    EXPECT_GT(tried, 200);
}

TEST(SelfIntersection, DegenerateFacesBoundNothingAndDoNotCrash) {
    const Vec3 a(0, 0, 0), b(4, 0, 0), c(0, 4, 0);
    // A zero-area triangle through a face (a segment piercing it) and a point on it.
    EXPECT_EQ(pair_count(a, b, c, {1, 1, -1}, {1, 1, 1}, {1, 1, 0.5}), 0);
    EXPECT_EQ(pair_count(a, b, c, {1, 1, 0}, {1, 1, 0}, {1, 1, 0}), 0);
    // A triangle given as the quad (p, q, r, r) keeps its real triangle; a quad of one point counts nothing.
    Mesh m;
    m.vertices = {a, b, c, {0, 0, 1}, {1, 1, -1}, {1, 2, 1}, {2, 1, 1}, {1, 1, 0}};
    m.quads = {{0, 1, 2, 3}, {4, 5, 6, 6}, {7, 7, 7, 7}};
    EXPECT_EQ(count_self_intersections(m).count, 1);
    const FaceIntersectionIndex index(m.vertices.data(), int64_t(m.vertices.size()), m.quads.data(), int64_t(m.quads.size()));
    EXPECT_FALSE(index.intersects_any(2));
    // Non-finite corners: the face is left out.
    m.vertices[5] = Vec3(std::numeric_limits<double>::quiet_NaN(), 2, 1);
    EXPECT_EQ(count_self_intersections(m).count, 0);
    m.vertices[5] = Vec3(std::numeric_limits<double>::infinity(), 2, 1);
    EXPECT_EQ(count_self_intersections(m).count, 0);
    EXPECT_EQ(count_self_intersections(Mesh()).count, 0);
    // Two coincident copies of one triangle overlap; of one segment, they do not.
    EXPECT_EQ(pair_count(a, b, c, a, b, c), 1);
    EXPECT_EQ(pair_count(a, b, b, a, b, b), 0);
}

TEST(SelfIntersection, RejectsIndicesOutOfRange) {
    Mesh m = cube_grid(2);
    m.quads[3][2] = int32_t(m.vertices.size());
    EXPECT_THROW(count_self_intersections(m), InvalidInput);
    m.quads[3][2] = -1;
    EXPECT_THROW(count_self_intersections(m), InvalidInput);
}

TEST(SelfIntersection, CrumpledMeshAgreesWithBruteForceForAnyThreadCount) {
    Mesh m = cube_grid(20, true);  // 2400 quads, edges about 0.08 long
    Rng rng(11);
    for (Vec3& p : m.vertices) p += 0.06 * Vec3(rng.normal(), rng.normal(), rng.normal());
    // And webs across the sphere between random vertices: faces far larger than the others.
    for (int web = 0; web < 30; ++web) {
        Quad q;
        for (int32_t& v : q) v = int32_t(rng.uniform() * double(m.vertices.size()));
        m.quads.push_back(q);
    }
    const SelfIntersections one = listed(m, 1), three = listed(m, 3);
    EXPECT_EQ(one.pairs, three.pairs);
    EXPECT_EQ(one.count, int64_t(one.pairs.size()));
    EXPECT_TRUE(std::is_sorted(one.pairs.begin(), one.pairs.end()));
    EXPECT_GT(one.count, 200) << "the noise should crumple the sphere";

    // Brute force: every pair of faces sharing no vertex whose boxes meet (faces whose boxes do
    // not meet cannot), each decided by an index of those two faces alone.
    std::vector<Vec3> lo, hi;
    for (const Quad& q : m.quads) {
        Vec3 l = m.vertices[size_t(q[0])], h = l;
        for (int32_t v : q) l = l.cwiseMin(m.vertices[size_t(v)]), h = h.cwiseMax(m.vertices[size_t(v)]);
        lo.push_back(l), hi.push_back(h);
    }
    std::vector<FacePair> brute;
    const int64_t nv = int64_t(m.vertices.size());
    for (size_t f = 0; f < m.quads.size(); ++f)
        for (size_t g = f + 1; g < m.quads.size(); ++g) {
            if ((lo[f].array() > hi[g].array()).any() || (lo[g].array() > hi[f].array()).any()) continue;
            const Quad two[2] = {m.quads[f], m.quads[g]};
            if (count_self_intersections(m.vertices.data(), nv, two, 2).count == 1) brute.push_back({int32_t(f), int32_t(g)});
        }
    EXPECT_EQ(one.pairs, brute);

    const FaceIntersectionIndex index(m.vertices.data(), nv, m.quads.data(), int64_t(m.quads.size()));
    std::vector<int64_t> involved(m.quads.size(), 0);
    for (const FacePair& p : brute) ++involved[size_t(p[0])], ++involved[size_t(p[1])];
    std::vector<int32_t> hits;
    for (size_t f = 0; f < m.quads.size(); ++f) {
        index.intersecting_faces(int32_t(f), hits);
        EXPECT_EQ(int64_t(hits.size()), involved[f]);
        EXPECT_EQ(index.intersects_any(int32_t(f)), involved[f] > 0);
    }
}

TEST(SelfIntersection, TrianglePairsAgreeWithFloatingPointWhereItIsUnambiguous) {
    // In general position a plain floating-point test is right; it must agree there. It clips
    // each triangle to the other's plane and compares the two spans on the planes' common line.
    Rng rng(5);
    int agree_meet = 0, agree_miss = 0;
    for (int trial = 0; trial < 20000; ++trial) {
        Vec3 p[6];
        for (Vec3& q : p) q = Vec3(rng.uniform(), rng.uniform(), rng.uniform());
        const Vec3 na = (p[1] - p[0]).cross(p[2] - p[0]), nb = (p[4] - p[3]).cross(p[5] - p[3]);
        double da[3], db[3];
        bool ambiguous = na.norm() < 1e-3 || nb.norm() < 1e-3 || na.normalized().cross(nb.normalized()).norm() < 1e-3;
        for (int i = 0; i < 3; ++i) {
            da[i] = nb.normalized().dot(p[i] - p[3]);
            db[i] = na.normalized().dot(p[3 + i] - p[0]);
            ambiguous = ambiguous || std::abs(da[i]) < 1e-6 || std::abs(db[i]) < 1e-6;
        }
        if (ambiguous) continue;
        auto one_side = [](const double* d) { return (d[0] > 0) == (d[1] > 0) && (d[1] > 0) == (d[2] > 0); };
        bool meet = false;
        if (!one_side(da) && !one_side(db)) {
            const Vec3 dir = na.cross(nb).normalized();
            auto span = [&](const Vec3* t, const double* d) {
                double lo = std::numeric_limits<double>::infinity(), hi = -lo;
                for (int i = 0; i < 3; ++i) {
                    const int j = (i + 1) % 3;
                    if ((d[i] > 0) == (d[j] > 0)) continue;
                    const double s = dir.dot(t[i] + (t[j] - t[i]) * (d[i] / (d[i] - d[j])));
                    lo = std::min(lo, s), hi = std::max(hi, s);
                }
                return std::make_pair(lo, hi);
            };
            const auto [alo, ahi] = span(p, da);
            const auto [blo, bhi] = span(p + 3, db);
            const double gap = std::min(ahi, bhi) - std::max(alo, blo);
            if (std::abs(gap) < 1e-6) continue;
            meet = gap > 0;
        }
        const int64_t exact = pair_count(p[0], p[1], p[2], p[3], p[4], p[5]);
        ASSERT_EQ(exact, meet ? 1 : 0) << "trial " << trial;
        (meet ? agree_meet : agree_miss)++;
    }
    EXPECT_GT(agree_meet, 1000);
    EXPECT_GT(agree_miss, 1000);
}

TEST(Predicates, ExactWhereFloatingPointIsNot) {
    // Points exactly on the plane z = x + y and one ulp off it.
    Rng rng(3);
    int naive_wrong_3d = 0, naive_wrong_2d = 0, tried = 0;
    for (int trial = 0; trial < 4000; ++trial) {
        Vec3 a, b, c, d, p, q, r;
        if (!on_plane(rng, coordinate(rng), a) || !on_plane(rng, coordinate(rng), b) || !on_plane(rng, coordinate(rng), c) ||
            !on_plane(rng, coordinate(rng), d) || !on_plane(rng, a.y(), p) || !on_plane(rng, a.y(), q) || !on_plane(rng, a.y(), r))
            continue;
        const int up = orient3d(a, b, c, a + Vec3(0, 0, 1e3 * (std::abs(a.z()) + 1)));
        if (up == 0) continue;  // a, b, c on one line
        ++tried;
        EXPECT_EQ(orient3d(a, b, c, d), 0);
        EXPECT_EQ(orient3d(a, b, c, nudged(d, 1e300)), up);
        EXPECT_EQ(orient3d(a, b, c, nudged(d, -1e300)), -up);
        EXPECT_EQ(orient3d(b, a, c, nudged(d, 1e300)), -up);  // swapping two points flips the sign
        const double naive = (b - a).cross(c - a).dot(nudged(d, 1e300) - a);
        naive_wrong_3d += ((naive > 0) - (naive < 0)) != up;
        // In 2D: with y shared, the projections onto (x, z) lie on the line z = x + y.
        const int left = orient2d(p, q, p + Vec3(0, 0, 1e3 * (std::abs(p.z()) + 1)), 0, 2);
        if (left == 0) continue;  // p = q
        EXPECT_EQ(orient2d(p, q, r, 0, 2), 0);
        EXPECT_EQ(orient2d(p, q, nudged(r, 1e300), 0, 2), left);
        EXPECT_EQ(orient2d(q, p, nudged(r, 1e300), 0, 2), -left);
        EXPECT_EQ(orient2d(p, q, nudged(r, -1e300), 0, 2), -left);
        const Vec3 s = nudged(r, 1e300);
        const double naive2 = (q.x() - p.x()) * (s.z() - p.z()) - (q.z() - p.z()) * (s.x() - p.x());
        naive_wrong_2d += ((naive2 > 0) - (naive2 < 0)) != left;
    }
    EXPECT_GT(tried, 3000);
    EXPECT_GT(naive_wrong_3d, 0) << "the test should hold cases that floating point alone gets wrong";
    EXPECT_GT(naive_wrong_2d, 0);
}
