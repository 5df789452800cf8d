#pragma once
// Section 5.1 of the paper: robust principal axes of a node's samples, the frame along which an
// alignment node of the kd-tree splits.
//
// The paper uses the RANSAC-based estimator of Liu & Ramani (2009). We use an iteratively
// reweighted (Huber M-estimator) covariance instead, because it is
//  - deterministic: no random sampling, the same samples in the same order give the same bits
//    (the paper notes its results vary slightly from run to run "due to the RANSAC-based
//    algorithm"; SPEC guarantee 6 forbids that);
//  - orientation-equivariant by construction: the weights depend only on Mahalanobis distances,
//    which a rotation of the samples leaves unchanged, so rotated samples give the rotated frame
//    (up to rounding), with the sign convention below;
//  - robust: a sample far from the bulk (an outlier, a stray scan point, heavy noise off the
//    surface) gets weight k / d instead of 1, so its pull on the covariance grows only linearly
//    with its distance instead of quadratically (breakdown point about 1 / (dim + 1) = 25%);
//  - cheap: one pass over the samples per iteration, no allocation, no sorting.
//
// Axis order and signs (what makes a rotated cloud give the rotated frame): columns ordered by
// decreasing robust variance; the first two oriented so that the weighted third moment of the
// samples along them is positive (the "heavier tail" points forward), falling back, when that
// moment is too small to tell from rounding (a symmetric shape), to making the largest
// component positive (deterministic, not equivariant: a symmetric shape has no preferred
// sign); the third column is their cross product, so the frame is a rotation.
#include "knn.h"
#include "types.h"

#include <Eigen/Core>
#include <memory>

namespace scanquad {

struct RobustAxesOptions {
    int iterations = 3;            //!< reweighting rounds after the plain (least-squares) estimate
    double huber_k = 2.0;          //!< samples beyond k (Mahalanobis) get weight k / d
    double regularization = 1e-3;  //!< added to the covariance, times its mean eigenvalue, before
                                   //!< inverting it (surfaces have one near-zero eigenvalue)
    int64_t max_samples = 4096;    //!< larger sets are estimated on every k-th sample (k the
                                   //!< smallest stride that keeps at most this many): deterministic,
                                   //!< and the cost of a node stays bounded
};

struct PrincipalAxes {
    Vec3 center = Vec3::Zero();                        //!< robust centre (weighted mean)
    Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();  //!< columns: the axes, a rotation
    Vec3 variances = Vec3::Zero();                     //!< robust variance along each column, decreasing
    Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  //!< robust (weighted) covariance
    Eigen::Matrix3d plain_covariance = Eigen::Matrix3d::Zero();  //!< least-squares covariance
    bool ok = false;  //!< false: fewer than 2 samples, no spread, or non-finite input
};

//! Robust principal axes of #n samples (see the file comment), estimated on at most
//! options.max_samples of them. Deterministic. plain_covariance is that of the samples used.
PrincipalAxes robust_principal_axes(const Vec3f* samples, int64_t n, const RobustAxesOptions& options = {});

//! Least-squares covariance of #n samples (float64 sums about the first sample).
Eigen::Matrix3d covariance_of(const Vec3f* samples, int64_t n);

//! The frame of a node below an alignment node: `inherited` (a rotation, the parent's axes),
//! turned as little as possible onto the node's well-determined principal directions. A
//! direction is well-determined when its robust variance differs from the others' by more than
//! the factor `distinct_ratio`. The most distinct axis (the long axis of a line-like node, the
//! normal of a flat one) is aligned first by the smallest rotation taking the nearest inherited
//! axis onto it; then, when the other two variances are distinct too, the frame turns about it
//! onto their directions. An isotropic node keeps `inherited`. Columns keep the inherited
//! order and signs, so the result is equivariant under rotations of samples and parent frame.
Eigen::Matrix3d follow_principal_axes(const PrincipalAxes& axes, const Eigen::Matrix3d& inherited,
                                      double distinct_ratio = 2.0);

//! Unit normals (unsigned) at a strided subsample of a cloud: the smallest principal direction
//! of each subsample point's k nearest subsample points. They give a node its normal tensor,
//! from which follow_feature_axes reads the direction along which the surface does not bend
//! (a tube's axis), which the samples' own covariance cannot see on a short, ring-like segment.
//! Deterministic; const queries may run on several threads. Keeps its own copy of the subsample.
class SampledNormals {
public:
    //! Normals at every s-th point of #P `points` (s the smallest stride that keeps at most
    //! `max_samples`), each from its `neighbors` nearest subsample points.
    explicit SampledNormals(const std::vector<Vec3f>& points, int64_t max_samples = 16384, int neighbors = 16);
    ~SampledNormals();
    SampledNormals(const SampledNormals&) = delete;
    SampledNormals& operator=(const SampledNormals&) = delete;

    //! The normal tensor of #n samples: the mean of n n^T over the normals at the subsample
    //! points nearest to (every s-th of, at most `max_queries` of) them. Trace 1, or zero when
    //! there are no samples or no normals.
    Eigen::Matrix3d tensor(const Vec3f* samples, int64_t n, int64_t max_queries = 256) const;

private:
    std::vector<Vec3f> points_;
    std::vector<Vec3> normals_;
    std::unique_ptr<NearestNeighbors> index_;
};

//! Like follow_principal_axes, but first turns the inherited frame onto the feature axis of
//! `normal_tensor` (see SampledNormals) when it has one: its least eigenvector, the direction
//! along which the normals do not change (a tube's axis, the straight direction of a curved
//! patch), when the middle eigenvalue is at least `feature_ratio` times the least one. The frame
//! then turns about that axis onto the samples' own principal direction across it when that one
//! is well-determined (`distinct_ratio`), else onto the normal tensor's leading direction (the
//! mean normal of a patch) when that is. Without a feature axis: follow_principal_axes.
Eigen::Matrix3d follow_feature_axes(const PrincipalAxes& axes, const Eigen::Matrix3d& normal_tensor,
                                    const Eigen::Matrix3d& inherited, double distinct_ratio = 2.0,
                                    double feature_ratio = 4.0);

//! Angle in radians of the rotation taking frame `a` to frame `b` (both rotations).
double frame_angle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b);

}  // namespace scanquad
