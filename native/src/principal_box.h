#pragma once
// The bounding box of a set of samples in their own principal frame (plain PCA about their
// centroid). Unlike a box along the world axes or along a parent node's frame, it stays tight
// across a thin part at any angle (a needle, a finger): the bound the tile rectification (adaptive
// mode) and the corner repair keep so that no vertex stands off such a part.
#include "types.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>

namespace scanquad {

struct PrincipalBox {
    Vec3 centre = Vec3::Zero();
    Eigen::Matrix3d frame = Eigen::Matrix3d::Identity();  //!< columns: the samples' principal axes
    Eigen::AlignedBox3d box;                              //!< in frame coordinates about centre; empty: no samples

    Vec3 local(const Vec3& p) const { return frame.transpose() * (p - centre); }
    void extend(const Vec3& p) { box.extend(local(p)); }
    //! Each side grows by `fraction` of the box's size along it, plus `absolute`.
    void grow(double fraction, double absolute) {
        if (box.isEmpty()) return;
        const Vec3 by = fraction * box.sizes() + Vec3::Constant(absolute);
        box.min() -= by;
        box.max() += by;
    }
    //! The middle of the box's three sides: the width of a thin part, the smaller tangent extent of
    //! a patch (where its normal extent is the smallest).
    double middle_size() const {
        if (box.isEmpty()) return 0.0;
        Vec3 s = box.sizes();
        std::sort(s.data(), s.data() + 3);
        return s[1];
    }
    //! True inside the box, and always for an empty one (no samples bound nothing).
    bool contains(const Vec3& p) const { return box.isEmpty() || box.contains(local(p)); }
    //! The nearest point inside the box: p itself (bit for bit) when inside or for an empty box.
    Vec3 clamp(const Vec3& p) const {
        if (box.isEmpty()) return p;
        const Vec3 q = local(p);
        if (box.contains(q)) return p;
        return centre + frame * q.cwiseMax(box.min()).cwiseMin(box.max());
    }
};

//! The box of the #n points sample(0) .. sample(n - 1) (each a Vec3) in their principal frame.
template <typename Sample>
PrincipalBox principal_box(int64_t n, const Sample& sample) {
    PrincipalBox b;
    if (n <= 0) return b;
    for (int64_t i = 0; i < n; ++i) b.centre += sample(i);
    b.centre /= double(n);
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    for (int64_t i = 0; i < n; ++i) {
        const Vec3 d = sample(i) - b.centre;
        scatter.noalias() += d * d.transpose();
    }
    b.frame = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter).eigenvectors();
    for (int64_t i = 0; i < n; ++i) b.extend(sample(i));
    return b;
}

}  // namespace scanquad
