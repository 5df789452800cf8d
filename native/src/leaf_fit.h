#pragma once
// Section 3.2 of the paper: one representative vertex per leaf, the mean of its samples projected
// onto their least-squares sphere; the plane fit (the mean) where the sphere is ill-posed.
#include "kdtree.h"
#include "progress.h"
#include "types.h"

namespace scanquad {

struct SphereFit {
    Vec3 center = Vec3::Zero();
    double radius = 0.0;
    bool ok = false;  //!< false: ill-conditioned (planar, collinear, too few samples) or non-finite
};

//! Least-squares sphere |s - c|^2 = r^2 through #n samples (equations 1-2, linearised in c and
//! r^2 - |c|^2). Needs at least 6 samples; solved in a centred, scaled frame for conditioning.
SphereFit fit_sphere(const Vec3f* samples, int64_t n);

struct LeafVertex {
    Vec3 position = Vec3::Zero();
    bool plane_fallback = false;  //!< the mean was used instead of the sphere projection
    bool clipped = false;         //!< the vertex was moved back into the leaf's bounding box
};

//! Equation 4: the mean projected onto the fitted sphere, with SPEC's plane fallback when the
//! fit is ill-posed or its radius exceeds `max_radius_ratio` times the leaf's bounding-box
//! diagonal, then clipped to the leaf's bounding box.
LeafVertex leaf_vertex(const Vec3f* samples, int64_t n, double max_radius_ratio = 10.0);

//! The same with the leaf's bounding box taken in the frame `axes` (a rotation whose columns are
//! the leaf's split axes, align="adaptive"): the box is the one the kd-tree's splits bound, so a
//! rotated leaf gives the rotated vertex.
LeafVertex leaf_vertex(const Vec3f* samples, int64_t n, const Eigen::Matrix3d& axes, double max_radius_ratio = 10.0);

struct LeafFitStats {
    int64_t plane_fallbacks = 0;
    int64_t clipped = 0;
};

//! #4T vertices, one per leaf in tree.leaves order; each leaf's box in its frame (frame_of). With
//! tree.leaf_samples, each leaf's first leaf_samples samples only (its largest piece).
std::vector<Vec3> fit_leaves(const std::vector<Vec3f>& points, const KdTree& tree, LeafFitStats& stats,
                             Progress* progress = nullptr);

//! The same on `threads` threads (the caller's included; 0: hardware concurrency), with results
//! identical to one thread. `progress` is called from the calling thread only; an exception in a
//! worker or from `progress` stops every thread and reaches the caller.
std::vector<Vec3> fit_leaves(const std::vector<Vec3f>& points, const KdTree& tree, LeafFitStats& stats,
                             Progress* progress, int threads);

}  // namespace scanquad
