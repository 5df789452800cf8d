#pragma once
// Robust orientation predicates: the sign of a determinant of double coordinates, exact. A
// floating-point filter (Shewchuk 1997, "Adaptive precision floating-point arithmetic and fast
// robust geometric predicates", error bounds A) decides almost every call; the rest are evaluated
// exactly with floating-point expansions. Exact as long as no intermediate product overflows or
// underflows (coordinate differences between about 1e-145 and 1e100 in magnitude, or zero).
#include "types.h"

namespace scanquad {

//! Sign of det[b - a, c - a, d - a]: +1, 0 (coplanar) or -1; the sign flips when two points swap.
int orient3d(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);

//! Sign of the 2D cross product (b - a) x (c - a) of points (a[u], a[v]), ... given by their
//! coordinates u and v: +1 when a, b, c turn counter-clockwise, 0 when collinear, -1 otherwise.
int orient2d(const Vec3& a, const Vec3& b, const Vec3& c, int u, int v);

}  // namespace scanquad
