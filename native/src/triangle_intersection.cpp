#include "triangle_intersection.h"

#include "predicates.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

namespace scanquad {
namespace {

// The exact tests below take closed triangles of nonzero area; (u, v) are the coordinates kept
// when a triangle is seen in 2D, which is one-to-one on its plane.
struct Corners {
    const Vec3* p[3];
};

bool point_in_triangle_2d(const Vec3& p, const Corners& t, int u, int v) {
    const int s0 = orient2d(*t.p[0], *t.p[1], p, u, v);
    const int s1 = orient2d(*t.p[1], *t.p[2], p, u, v);
    const int s2 = orient2d(*t.p[2], *t.p[0], p, u, v);
    return !((s0 > 0 || s1 > 0 || s2 > 0) && (s0 < 0 || s1 < 0 || s2 < 0));
}

bool segments_meet_2d(const Vec3& p, const Vec3& q, const Vec3& r, const Vec3& s, int u, int v) {
    const int o1 = orient2d(p, q, r, u, v), o2 = orient2d(p, q, s, u, v);
    if (o1 == 0 && o2 == 0) {  // on one line: do the spans overlap along a coordinate that varies?
        const int c = p[u] != q[u] ? u : v;
        return std::max(std::min(p[c], q[c]), std::min(r[c], s[c])) <= std::min(std::max(p[c], q[c]), std::max(r[c], s[c]));
    }
    const int o3 = orient2d(r, s, p, u, v), o4 = orient2d(r, s, q, u, v);
    return o1 * o2 <= 0 && o3 * o4 <= 0;
}

// Segment pq lying in the plane of triangle t.
bool segment_meets_triangle_2d(const Vec3& p, const Vec3& q, const Corners& t, int u, int v) {
    if (point_in_triangle_2d(p, t, u, v) || point_in_triangle_2d(q, t, u, v)) return true;
    for (int i = 0; i < 3; ++i)
        if (segments_meet_2d(p, q, *t.p[i], *t.p[(i + 1) % 3], u, v)) return true;
    return false;
}

// Segment pq whose ends lie on the sides sp and sq of t's plane (orient3d signs).
bool segment_meets_triangle(const Vec3& p, const Vec3& q, int sp, int sq, const Corners& t, int u, int v) {
    if (sp == 0 && sq == 0) return segment_meets_triangle_2d(p, q, t, u, v);
    if (sp == sq) return false;
    // pq reaches t's plane, and the line pq is not in it: it passes through t when it sees t's
    // edges all turn one way (or lies on one).
    const int s0 = orient3d(p, q, *t.p[0], *t.p[1]);
    const int s1 = orient3d(p, q, *t.p[1], *t.p[2]);
    const int s2 = orient3d(p, q, *t.p[2], *t.p[0]);
    return !((s0 > 0 || s1 > 0 || s2 > 0) && (s0 < 0 || s1 < 0 || s2 < 0));
}

bool all_one_side(const int s[3]) {
    return (s[0] > 0 && s[1] > 0 && s[2] > 0) || (s[0] < 0 && s[1] < 0 && s[2] < 0);
}

// When the planes differ, the triangles' intersection lies on the planes' common line, where each
// triangle covers an interval whose ends are on its edges: the intervals meet exactly when an edge
// of one triangle meets the other triangle.
bool corners_meet(const Corners& a, int a_axis, const Corners& b, int b_axis) {
    int sb[3], sa[3];
    for (int i = 0; i < 3; ++i) sb[i] = orient3d(*a.p[0], *a.p[1], *a.p[2], *b.p[i]);
    if (all_one_side(sb)) return false;
    const int au = (a_axis + 1) % 3, av = (a_axis + 2) % 3, bu = (b_axis + 1) % 3, bv = (b_axis + 2) % 3;
    if (sb[0] == 0 && sb[1] == 0 && sb[2] == 0) {  // one plane: an edge of a meets b, or a holds b
        for (int i = 0; i < 3; ++i)
            if (segment_meets_triangle_2d(*a.p[i], *a.p[(i + 1) % 3], b, au, av)) return true;
        return point_in_triangle_2d(*b.p[0], a, au, av);
    }
    for (int i = 0; i < 3; ++i) sa[i] = orient3d(*b.p[0], *b.p[1], *b.p[2], *a.p[i]);
    if (all_one_side(sa)) return false;
    for (int i = 0; i < 3; ++i) {
        const int j = (i + 1) % 3;
        if (segment_meets_triangle(*a.p[i], *a.p[j], sa[i], sa[j], b, bu, bv)) return true;
        if (segment_meets_triangle(*b.p[i], *b.p[j], sb[i], sb[j], a, au, av)) return true;
    }
    return false;
}

}  // namespace

int projection_axis(const Vec3& a, const Vec3& b, const Vec3& c) {
    const Vec3 n = (b - a).cross(c - a);
    int first = 0;
    if (std::abs(n[1]) > std::abs(n[first])) first = 1;
    if (std::abs(n[2]) > std::abs(n[first])) first = 2;
    for (int k = 0; k < 3; ++k) {
        const int axis = (first + k) % 3;
        if (orient2d(a, b, c, (axis + 1) % 3, (axis + 2) % 3) != 0) return axis;
    }
    return -1;
}

bool triangles_meet(const Vec3& a0, const Vec3& a1, const Vec3& a2, int a_axis, const Vec3& b0, const Vec3& b1,
                    const Vec3& b2, int b_axis) {
    return corners_meet(Corners{{&a0, &a1, &a2}}, a_axis, Corners{{&b0, &b1, &b2}}, b_axis);
}

bool triangles_meet(const Vec3& a0, const Vec3& a1, const Vec3& a2, const Vec3& b0, const Vec3& b1, const Vec3& b2) {
    const int a_axis = projection_axis(a0, a1, a2), b_axis = projection_axis(b0, b1, b2);
    return a_axis >= 0 && b_axis >= 0 && triangles_meet(a0, a1, a2, a_axis, b0, b1, b2, b_axis);
}

}  // namespace scanquad
