#pragma once
// Whether two triangles share a point, decided exactly on the orientation predicates of
// predicates.h: the answer does not depend on rounding. Triangles are closed (touching at a point
// or along a piece of edge is meeting) and of nonzero area.
#include "types.h"

namespace scanquad {

//! The coordinate (0, 1 or 2) to drop so that triangle abc is seen one-to-one in 2D: its
//! normal's largest, checked exactly; -1 when its area is exactly zero (repeated or collinear
//! corners).
int projection_axis(const Vec3& a, const Vec3& b, const Vec3& c);

//! Whether the closed triangles (a0, a1, a2) and (b0, b1, b2) share a point. Both must have
//! nonzero area; a_axis and b_axis are their projection_axis.
bool triangles_meet(const Vec3& a0, const Vec3& a1, const Vec3& a2, int a_axis, const Vec3& b0, const Vec3& b1,
                    const Vec3& b2, int b_axis);

//! The same for any two triangles: false when either has zero area.
bool triangles_meet(const Vec3& a0, const Vec3& a1, const Vec3& a2, const Vec3& b0, const Vec3& b1, const Vec3& b2);

}  // namespace scanquad
