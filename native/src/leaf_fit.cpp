#include "leaf_fit.h"

#include "parallel.h"

#include <Eigen/Dense>
#include <atomic>
#include <cmath>
#include <chrono>
#include <thread>

namespace scanquad {
namespace {

// The coordinates a leaf is fitted and clipped in: the world axes, or a rotation's columns.
struct WorldAxes {
    Vec3 in(const Vec3f& p) const { return p.cast<double>(); }
    Vec3 out(const Vec3& q) const { return q; }
};
struct RotatedAxes {
    Eigen::Matrix3d axes, inverse;  // inverse = axes^T
    Vec3 in(const Vec3f& p) const { return inverse * p.cast<double>(); }
    Vec3 out(const Vec3& q) const { return axes * q; }
};

struct Frame {
    Vec3 mean = Vec3::Zero(), lo, hi;
    double half_diagonal = 0.0;
};

template <typename Axes>
Frame leaf_frame(const Vec3f* s, int64_t n, const Axes& axes) {
    Frame f;
    f.lo = f.hi = axes.in(s[0]);
    for (int64_t i = 0; i < n; ++i) {
        const Vec3 p = axes.in(s[i]);
        f.mean += p;
        f.lo = f.lo.cwiseMin(p);
        f.hi = f.hi.cwiseMax(p);
    }
    f.mean /= double(n);
    f.half_diagonal = 0.5 * (f.hi - f.lo).norm();
    return f;
}

// The fit in the frame centred at the mean and scaled by the half diagonal.
template <typename Axes>
SphereFit fit_in_frame(const Vec3f* s, int64_t n, const Frame& f, const Axes& axes) {
    SphereFit fit;
    if (n < 6 || !(f.half_diagonal > 0.0)) return fit;
    Eigen::Matrix4d normal = Eigen::Matrix4d::Zero();
    Eigen::Vector4d rhs = Eigen::Vector4d::Zero();
    const double inv = 1.0 / f.half_diagonal;
    for (int64_t i = 0; i < n; ++i) {
        const Vec3 q = (axes.in(s[i]) - f.mean) * inv;
        const Eigen::Vector4d a(2.0 * q.x(), 2.0 * q.y(), 2.0 * q.z(), 1.0);
        normal.noalias() += a * a.transpose();
        rhs.noalias() += a * q.squaredNorm();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(normal);
    const auto& ev = eig.eigenvalues();
    if (!(ev[0] > 1e-9 * ev[3])) return fit;  // planar or collinear samples: no unique sphere
    const Eigen::Vector4d x = eig.eigenvectors() * ((eig.eigenvectors().transpose() * rhs).cwiseQuotient(ev));
    const Vec3 c = x.head<3>();
    const double r2 = x[3] + c.squaredNorm();
    if (!(r2 > 0.0) || !std::isfinite(r2)) return fit;
    fit.center = c;
    fit.radius = std::sqrt(r2);
    fit.ok = true;
    return fit;
}

template <typename Axes>
LeafVertex vertex_in(const Vec3f* samples, int64_t n, double max_radius_ratio, const Axes& axes) {
    LeafVertex out;
    const Frame f = leaf_frame(samples, n, axes);
    out.position = f.mean;
    const SphereFit fit = fit_in_frame(samples, n, f, axes);
    // In the frame the mean is the origin and the leaf's diagonal is 2.
    const double dist = fit.center.norm();
    if (!fit.ok || fit.radius > 2.0 * max_radius_ratio || !(dist > 1e-12)) {
        out.plane_fallback = true;
    } else {
        const Vec3 local = fit.center - fit.radius * fit.center / dist;  // equation 4 with P = 0
        out.position = f.mean + f.half_diagonal * local;
        if (!out.position.allFinite()) {
            out.position = f.mean;
            out.plane_fallback = true;
        }
    }
    const Vec3 clipped = out.position.cwiseMax(f.lo).cwiseMin(f.hi);
    out.clipped = (clipped != out.position);
    out.position = axes.out(clipped);
    return out;
}

}  // namespace

SphereFit fit_sphere(const Vec3f* samples, int64_t n) {
    if (n <= 0) return {};
    const Frame f = leaf_frame(samples, n, WorldAxes{});
    SphereFit fit = fit_in_frame(samples, n, f, WorldAxes{});
    if (!fit.ok) return fit;
    fit.center = f.mean + f.half_diagonal * fit.center;
    fit.radius *= f.half_diagonal;
    return fit;
}

LeafVertex leaf_vertex(const Vec3f* samples, int64_t n, double max_radius_ratio) {
    return vertex_in(samples, n, max_radius_ratio, WorldAxes{});
}

LeafVertex leaf_vertex(const Vec3f* samples, int64_t n, const Eigen::Matrix3d& axes, double max_radius_ratio) {
    return vertex_in(samples, n, max_radius_ratio, RotatedAxes{axes, axes.transpose()});
}

std::vector<Vec3> fit_leaves(const std::vector<Vec3f>& points, const KdTree& tree, LeafFitStats& stats,
                             Progress* progress) {
    return fit_leaves(points, tree, stats, progress, 1);
}

std::vector<Vec3> fit_leaves(const std::vector<Vec3f>& points, const KdTree& tree, LeafFitStats& stats,
                             Progress* progress, int threads) {
    const int64_t count = int64_t(tree.leaves.size());
    std::vector<Vec3> vertices(static_cast<size_t>(count));
    // Leaves are handed out in blocks; each leaf's vertex depends on its samples only, so the
    // result does not depend on which thread fits which block.
    constexpr int64_t kBlock = 256;
    const int64_t blocks = (count + kBlock - 1) / kBlock;
    std::atomic<int64_t> next{0}, done{0}, fallbacks{0}, clipped{0};
    std::atomic<bool> stop{false};
    auto work = [&](bool caller) {
        int64_t my_fallbacks = 0, my_clipped = 0;
        for (int64_t blk; !stop.load(std::memory_order_relaxed) && (blk = next.fetch_add(1)) < blocks;) {
            const int64_t end = std::min(count, (blk + 1) * kBlock);
            for (int64_t l = blk * kBlock; l < end; ++l) {
                const int32_t id = tree.leaves[size_t(l)];
                const KdNode& leaf = tree.nodes[size_t(id)];
                // With pieces (kdtree.h), the leaf's largest piece alone: its crumbs are of another surface.
                const int64_t n = tree.leaf_samples.empty() ? leaf.end - leaf.begin : tree.leaf_samples[size_t(l)];
                const LeafVertex v = leaf.frame < 0
                    ? leaf_vertex(points.data() + leaf.begin, n)
                    : leaf_vertex(points.data() + leaf.begin, n, tree.frames[size_t(leaf.frame)]);
                vertices[size_t(l)] = v.position;
                my_fallbacks += v.plane_fallback;
                my_clipped += v.clipped;
            }
            const int64_t now = done.fetch_add(end - blk * kBlock) + (end - blk * kBlock);
            if (caller && progress) progress->update(double(now) / double(count));
        }
        fallbacks += my_fallbacks;
        clipped += my_clipped;
    };
    run_on_threads(int(std::min<int64_t>(resolve_threads(threads), blocks)), stop, work, [&] {
        // The caller reports at least once, and keeps reporting while the workers finish.
        if (progress) progress->update(double(done.load()) / double(count));
        while (progress && done.load() < count && !stop.load()) {
            std::this_thread::sleep_for(std::chrono::milliseconds(5));
            progress->update(double(done.load()) / double(count));
        }
    });
    stats.plane_fallbacks += fallbacks.load();
    stats.clipped += clipped.load();
    return vertices;
}

}  // namespace scanquad
