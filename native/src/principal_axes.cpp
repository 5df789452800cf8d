#include "principal_axes.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <vector>

namespace scanquad {
namespace {

// Weighted sums about a fixed shift, in float64.
struct Sums {
    double weight = 0.0;
    Vec3 first = Vec3::Zero();
    Eigen::Matrix3d second = Eigen::Matrix3d::Zero();

    // Mean and covariance of the weighted samples.
    void finish(const Vec3& shift, Vec3& mean, Eigen::Matrix3d& cov) const {
        const Vec3 d = first / weight;
        mean = shift + d;
        cov = second / weight - d * d.transpose();
        cov = 0.5 * (cov + cov.transpose());
    }
};

Sums plain_sums(const Vec3f* s, int64_t n, const Vec3& shift) {
    Sums sums;
    for (int64_t i = 0; i < n; ++i) {
        const Vec3 d = s[i].cast<double>() - shift;
        sums.first += d;
        sums.second.noalias() += d * d.transpose();
    }
    sums.weight = double(n);
    return sums;
}

// Sign of one axis: the weighted third moment along it, or the largest component.
Vec3 oriented(const Vec3& axis, double third_moment, double variance, double weight) {
    const double scale = weight * std::pow(std::max(variance, 0.0), 1.5);
    double sign;
    if (std::abs(third_moment) > 1e-6 * scale && scale > 0.0) {
        sign = third_moment > 0.0 ? 1.0 : -1.0;
    } else {
        int big = 0;
        for (int k = 1; k < 3; ++k)
            if (std::abs(axis[k]) > std::abs(axis[big]) + 1e-12) big = k;
        sign = axis[big] >= 0.0 ? 1.0 : -1.0;
    }
    return sign * axis;
}

}  // namespace

Eigen::Matrix3d covariance_of(const Vec3f* samples, int64_t n) {
    if (n <= 0) return Eigen::Matrix3d::Zero();
    const Vec3 shift = samples[0].cast<double>();
    Vec3 mean;
    Eigen::Matrix3d cov;
    plain_sums(samples, n, shift).finish(shift, mean, cov);
    return cov;
}

namespace {

// The smallest rotation taking unit vector a onto unit vector b (a . b > 0).
Eigen::Matrix3d rotation_between(const Vec3& a, const Vec3& b) {
    const Vec3 k = a.cross(b);
    const double c = a.dot(b);
    Eigen::Matrix3d K;
    K << 0, -k.z(), k.y(), k.z(), 0, -k.x(), -k.y(), k.x(), 0;
    return Eigen::Matrix3d::Identity() + K + K * K / (1.0 + c);
}

// Index of the column of `frame` nearest to the line of `v`.
int nearest_column(const Eigen::Matrix3d& frame, const Vec3& v) {
    int best = 0;
    for (int k = 1; k < 3; ++k)
        if (std::abs(frame.col(k).dot(v)) > std::abs(frame.col(best).dot(v))) best = k;
    return best;
}

// `frame` turned by the smallest rotation taking its column nearest to the line of `v` onto it
// (sign kept); returns that column's index.
int turn_onto(Eigen::Matrix3d& frame, Vec3 v) {
    const int k = nearest_column(frame, v);
    if (v.dot(frame.col(k)) < 0.0) v = -v;
    frame = rotation_between(frame.col(k), v) * frame;
    frame.col(k) = v;
    return k;
}

// `frame` turned about its column k so that the nearer of the two others lands on the line of
// `w` (made perpendicular to column k first). No-op when w is (nearly) parallel to column k.
void turn_about(Eigen::Matrix3d& frame, int k, Vec3 w) {
    const Vec3 v = frame.col(k);
    w -= w.dot(v) * v;
    if (!(w.norm() > 1e-9)) return;
    w.normalize();
    const int j0 = (k + 1) % 3, j1 = (k + 2) % 3;
    const int j = std::abs(frame.col(j0).dot(w)) >= std::abs(frame.col(j1).dot(w)) ? j0 : j1;
    if (w.dot(frame.col(j)) < 0.0) w = -w;
    frame = rotation_between(frame.col(j), w) * frame;
    frame.col(k) = v;
    frame.col(j) = w;
}

Eigen::Matrix3d orthonormalised(Eigen::Matrix3d frame) {
    const Vec3 c0 = frame.col(0).normalized();
    const Vec3 c1 = (frame.col(1) - frame.col(1).dot(c0) * c0).normalized();
    frame.col(0) = c0;
    frame.col(1) = c1;
    frame.col(2) = c0.cross(c1);
    return frame;
}

}  // namespace

Eigen::Matrix3d follow_principal_axes(const PrincipalAxes& pa, const Eigen::Matrix3d& inherited, double distinct_ratio) {
    if (!pa.ok) return inherited;
    const Vec3& var = pa.variances;  // decreasing
    const double tiny = 1e-300;
    const double gap_top = std::log((var[0] + tiny) / (var[1] + tiny));
    const double gap_low = std::log((var[1] + tiny) / (var[2] + tiny));
    const double need = std::log(distinct_ratio);
    if (std::max(gap_top, gap_low) < need) return inherited;  // isotropic: nothing to follow
    // The most distinct direction first: the long axis (line-like) or the normal (flat).
    const int lead = gap_top >= gap_low ? 0 : 2;
    const int rest = lead == 0 ? 1 : 0;  // one of the other two principal directions
    const double other_gap = lead == 0 ? gap_low : gap_top;
    Eigen::Matrix3d frame = inherited;
    const int k = turn_onto(frame, pa.axes.col(lead));
    // Then about it, so that the nearer of the two other columns lands on a principal direction.
    if (other_gap >= need) turn_about(frame, k, pa.axes.col(rest));
    frame = orthonormalised(frame);  // a rotation, columns in the inherited order
    return frame.allFinite() ? frame : inherited;
}

Eigen::Matrix3d follow_feature_axes(const PrincipalAxes& pa, const Eigen::Matrix3d& normal_tensor,
                                    const Eigen::Matrix3d& inherited, double distinct_ratio, double feature_ratio) {
    if (!pa.ok || !normal_tensor.allFinite() || !(normal_tensor.trace() > 0.0))
        return follow_principal_axes(pa, inherited, distinct_ratio);
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(normal_tensor);
    if (eig.info() != Eigen::Success) return follow_principal_axes(pa, inherited, distinct_ratio);
    const Vec3 lam = eig.eigenvalues().cwiseMax(0.0);  // increasing
    // Normals must turn by a few degrees across the node before its straight direction means
    // anything (a flat patch's normals differ by noise only): 1e-3 is about 2 degrees rms.
    if (!(lam[1] > 1e-3) || !(lam[1] >= feature_ratio * lam[0])) return follow_principal_axes(pa, inherited, distinct_ratio);
    Eigen::Matrix3d frame = inherited;
    const int k = turn_onto(frame, eig.eigenvectors().col(0));
    const Vec3 a = frame.col(k);
    // Across the feature axis: the samples' principal directions projected onto its normal plane.
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - a * a.transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> across(P * pa.covariance * P);
    const Vec3 var = across.eigenvalues().cwiseMax(0.0);  // increasing; var[0] ~ 0 (along a)
    if (across.info() == Eigen::Success && var[2] >= distinct_ratio * var[1])
        turn_about(frame, k, across.eigenvectors().col(2));
    else if (lam[2] >= distinct_ratio * lam[1])
        turn_about(frame, k, eig.eigenvectors().col(2));
    frame = orthonormalised(frame);
    return frame.allFinite() ? frame : inherited;
}

SampledNormals::SampledNormals(const std::vector<Vec3f>& points, int64_t max_samples, int neighbors) {
    const int64_t total = int64_t(points.size());
    const int64_t stride = max_samples > 0 ? std::max<int64_t>(1, (total + max_samples - 1) / max_samples) : 1;
    for (int64_t i = 0; i < total; i += stride) points_.push_back(points[size_t(i)]);
    if (points_.size() < 3) return;
    index_ = std::make_unique<NearestNeighbors>(points_);
    normals_.assign(points_.size(), Vec3::Zero());
    std::vector<uint32_t> idx;
    std::vector<double> d2;
    for (size_t i = 0; i < points_.size(); ++i) {
        index_->knn(points_[i].cast<double>(), neighbors, idx, d2);
        if (idx.size() < 3) continue;
        Vec3 mean = Vec3::Zero();
        for (uint32_t j : idx) mean += points_[j].cast<double>();
        mean /= double(idx.size());
        Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
        for (uint32_t j : idx) {
            const Vec3 d = points_[j].cast<double>() - mean;
            cov.noalias() += d * d.transpose();
        }
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
        eig.computeDirect(cov);  // closed form: a few times faster than the iterative solver
        const Vec3 ev = eig.eigenvalues();
        if (!(ev[1] > 1e-12 * ev[2])) continue;  // collinear neighbours: no plane, no normal
        const Vec3 n = eig.eigenvectors().col(0);
        if (n.allFinite()) normals_[i] = n.normalized();
    }
}

SampledNormals::~SampledNormals() = default;

Eigen::Matrix3d SampledNormals::tensor(const Vec3f* samples, int64_t n, int64_t max_queries) const {
    Eigen::Matrix3d t = Eigen::Matrix3d::Zero();
    if (!index_ || n <= 0) return t;
    const int64_t stride = max_queries > 0 ? std::max<int64_t>(1, (n + max_queries - 1) / max_queries) : 1;
    std::vector<uint32_t> idx;
    std::vector<double> d2;
    double count = 0.0;
    for (int64_t i = 0; i < n; i += stride) {
        index_->knn(samples[i].cast<double>(), 1, idx, d2);
        if (idx.empty()) continue;
        const Vec3& nrm = normals_[idx[0]];
        if (nrm.isZero()) continue;
        t.noalias() += nrm * nrm.transpose();
        count += 1.0;
    }
    return count > 0.0 ? Eigen::Matrix3d(t / count) : t;
}

double frame_angle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
    const double c = 0.5 * ((a.transpose() * b).trace() - 1.0);
    return std::acos(std::clamp(c, -1.0, 1.0));
}

PrincipalAxes robust_principal_axes(const Vec3f* all, int64_t total, const RobustAxesOptions& options) {
    PrincipalAxes out;
    if (total < 2) return out;
    // A strided subsample of large sets (copied once: the passes below then stay in cache).
    const int64_t stride = options.max_samples > 0 ? (total + options.max_samples - 1) / options.max_samples : 1;
    std::vector<Vec3f> picked;
    const Vec3f* samples = all;
    int64_t n = total;
    if (stride > 1) {
        picked.reserve(size_t(total / stride + 1));
        for (int64_t i = 0; i < total; i += stride) picked.push_back(all[i]);
        samples = picked.data();
        n = int64_t(picked.size());
    }
    const Vec3 shift = samples[0].cast<double>();
    Vec3 center;
    Eigen::Matrix3d cov;
    plain_sums(samples, n, shift).finish(shift, center, cov);
    if (!cov.allFinite() || !(cov.trace() > 0.0)) return out;
    out.plain_covariance = cov;

    // Huber M-estimation of location and scatter: weights min(1, k / d) on the Mahalanobis
    // distance d under the current (regularised) covariance; one pass per round.
    const double k = options.huber_k;
    double weight = double(n);
    for (int it = 0; it < options.iterations; ++it) {
        const double ridge = options.regularization * cov.trace() / 3.0;
        const Eigen::Matrix3d inv = (cov + ridge * Eigen::Matrix3d::Identity()).inverse();
        const Eigen::Matrix3f inv_f = inv.cast<float>();
        const Vec3f c_f = center.cast<float>();
        Sums sums;
        for (int64_t i = 0; i < n; ++i) {
            const Vec3f df = samples[i] - c_f;
            const float d2 = df.dot(inv_f * df);
            const double w = d2 > float(k * k) ? k / std::sqrt(double(d2)) : 1.0;
            const Vec3 d = df.cast<double>();
            sums.weight += w;
            sums.first += w * d;
            sums.second.noalias() += w * (d * d.transpose());
        }
        if (!(sums.weight > 0.0)) break;
        Vec3 next_center;
        Eigen::Matrix3d next_cov;
        sums.finish(center, next_center, next_cov);
        if (!next_cov.allFinite() || !(next_cov.trace() > 0.0)) break;
        center = next_center;
        cov = next_cov;
        weight = sums.weight;
    }

    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    if (eig.info() != Eigen::Success) return out;
    // Eigen sorts increasing: reverse to decreasing variance.
    Vec3 var(eig.eigenvalues()[2], eig.eigenvalues()[1], eig.eigenvalues()[0]);
    Eigen::Matrix3d axes;
    axes.col(0) = eig.eigenvectors().col(2);
    axes.col(1) = eig.eigenvectors().col(1);
    axes.col(2) = eig.eigenvectors().col(0);

    // Weighted third moments along the first two axes, with the final weights.
    {
        const double ridge = options.regularization * cov.trace() / 3.0;
        const Eigen::Matrix3f inv_f = (cov + ridge * Eigen::Matrix3d::Identity()).inverse().cast<float>();
        const Vec3f c_f = center.cast<float>();
        const Vec3f a0 = axes.col(0).cast<float>(), a1 = axes.col(1).cast<float>();
        double m0 = 0.0, m1 = 0.0;
        for (int64_t i = 0; i < n; ++i) {
            const Vec3f df = samples[i] - c_f;
            const float d2 = df.dot(inv_f * df);
            const double w = d2 > float(k * k) ? k / std::sqrt(double(d2)) : 1.0;
            const double t0 = df.dot(a0), t1 = df.dot(a1);
            m0 += w * t0 * t0 * t0;
            m1 += w * t1 * t1 * t1;
        }
        axes.col(0) = oriented(axes.col(0), m0, var[0], weight);
        axes.col(1) = oriented(axes.col(1), m1, var[1], weight);
        axes.col(2) = axes.col(0).cross(axes.col(1)).normalized();
    }
    if (!axes.allFinite()) return out;
    out.center = center;
    out.axes = axes;
    out.variances = var.cwiseMax(0.0);
    out.covariance = cov;
    out.ok = true;
    return out;
}

}  // namespace scanquad
