#include "smoothing.h"

#include "self_intersection.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

namespace scanquad {
namespace {

// Compressed lists per vertex: edge neighbours (sorted, unique) and incident faces.
struct Adjacency {
    std::vector<int64_t> nbr_start, face_start;
    std::vector<int32_t> nbrs, faces;

    explicit Adjacency(const Mesh& m) {
        const size_t nv = m.vertices.size();
        std::vector<std::vector<int32_t>> n(nv), f(nv);
        for (size_t fi = 0; fi < m.quads.size(); ++fi) {
            const Quad& q = m.quads[fi];
            for (int k = 0; k < 4; ++k) {
                const size_t v = size_t(q[size_t(k)]);
                n[v].push_back(q[size_t((k + 1) % 4)]);
                n[v].push_back(q[size_t((k + 3) % 4)]);
                f[v].push_back(int32_t(fi));
            }
        }
        nbr_start.assign(nv + 1, 0);
        face_start.assign(nv + 1, 0);
        for (size_t v = 0; v < nv; ++v) {
            std::sort(n[v].begin(), n[v].end());
            n[v].erase(std::unique(n[v].begin(), n[v].end()), n[v].end());
            nbr_start[v + 1] = nbr_start[v] + int64_t(n[v].size());
            face_start[v + 1] = face_start[v] + int64_t(f[v].size());
            nbrs.insert(nbrs.end(), n[v].begin(), n[v].end());
            faces.insert(faces.end(), f[v].begin(), f[v].end());
        }
    }
};

Vec3 closest_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
    // Ericson, Real-Time Collision Detection, 5.1.5.
    const Vec3 ab = b - a, ac = c - a, ap = p - a;
    const double d1 = ab.dot(ap), d2 = ac.dot(ap);
    if (d1 <= 0 && d2 <= 0) return a;
    const Vec3 bp = p - b;
    const double d3 = ab.dot(bp), d4 = ac.dot(bp);
    if (d3 >= 0 && d4 <= d3) return b;
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + (d1 / (d1 - d3)) * ab;
    const Vec3 cp = p - c;
    const double d5 = ab.dot(cp), d6 = ac.dot(cp);
    if (d6 >= 0 && d5 <= d6) return c;
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + (d2 / (d2 - d6)) * ac;
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
    const double denom = va + vb + vc;
    if (!(std::abs(denom) > 0.0)) return a;  // degenerate triangle: fall back to a corner
    const double v = vb / denom, w = vc / denom;
    return a + v * ab + w * ac;
}

// The samples' mean distance to a mesh whose topology is fixed: each sample's candidate faces
// (those with the nearest centres) are found once, so each evaluation only measures distances.
constexpr size_t kFinalCheckSamples = 200000;

class FixedCandidates {
public:
    // At most `max_samples` evenly strided samples take part: the mean of 100k of them decides a
    // round as well as all of them, and keeps a round's cost bounded on 10M-point clouds.
    FixedCandidates(const std::vector<Vec3f>& samples, const Mesh& mesh, int k, size_t max_samples = 100000)
        : k_(k) {
        const size_t stride = std::max<size_t>(1, (samples.size() + max_samples - 1) / max_samples);
        for (size_t i = 0; i < samples.size(); i += stride) samples_.push_back(samples[i]);
        std::vector<Vec3> centres(mesh.quads.size());
        for (size_t f = 0; f < centres.size(); ++f) {
            const Quad& q = mesh.quads[f];
            centres[f] = 0.25 * (mesh.vertices[size_t(q[0])] + mesh.vertices[size_t(q[1])] +
                                 mesh.vertices[size_t(q[2])] + mesh.vertices[size_t(q[3])]);
        }
        const NearestNeighbors index(centres);
        k_ = int(std::min<size_t>(size_t(k), centres.size()));
        faces_.resize(samples_.size() * size_t(k_));
        std::vector<uint32_t> idx;
        std::vector<double> d2;
        for (size_t i = 0; i < samples_.size(); ++i) {
            index.knn(samples_[i].cast<double>(), k_, idx, d2);
            for (int j = 0; j < k_; ++j) faces_[i * size_t(k_) + size_t(j)] = idx[size_t(std::min<int>(j, int(idx.size()) - 1))];
        }
    }
    double mean(const Mesh& mesh) const {
        double sum = 0.0;
        const auto& v = mesh.vertices;
        for (size_t i = 0; i < samples_.size(); ++i) {
            const Vec3 p = samples_[i].cast<double>();
            double best = HUGE_VAL;
            for (int j = 0; j < k_; ++j) {
                const Quad& q = mesh.quads[faces_[i * size_t(k_) + size_t(j)]];
                best = std::min({best, (p - closest_on_triangle(p, v[size_t(q[0])], v[size_t(q[1])], v[size_t(q[2])])).squaredNorm(),
                                 (p - closest_on_triangle(p, v[size_t(q[0])], v[size_t(q[2])], v[size_t(q[3])])).squaredNorm()});
            }
            sum += std::sqrt(best);
        }
        return samples_.empty() ? 0.0 : sum / double(samples_.size());
    }

private:
    std::vector<Vec3f> samples_;
    int k_;
    std::vector<uint32_t> faces_;
};

}  // namespace

SampleSurface::SampleSurface(const std::vector<Vec3f>& samples, int k)
    : samples_(samples), index_(samples), k_(std::max(3, k)) {}

void SampleSurface::nearest(const Vec3& p, int k, std::vector<uint32_t>& indices) const {
    std::vector<double> d2;
    index_.knn(p, k, indices, d2);
}

double SampleSurface::nearest_distance(const Vec3& p) const {
    std::vector<uint32_t> idx;
    std::vector<double> d2;
    index_.knn(p, 1, idx, d2);
    return d2.empty() ? 0.0 : std::sqrt(d2[0]);
}

namespace {

// The weighted plane of samples idx (weights w): centroid c and the covariance's eigen frame.
bool weighted_plane(const std::vector<Vec3f>& samples, const std::vector<uint32_t>& idx, const std::vector<double>& w,
                    Vec3& c, Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>& eig) {
    c = Vec3::Zero();
    double wsum = 0.0;
    for (size_t i = 0; i < idx.size(); ++i) {
        c += w[i] * samples[idx[i]].cast<double>();
        wsum += w[i];
    }
    if (!(wsum > 0.0)) return false;
    c /= wsum;
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (size_t i = 0; i < idx.size(); ++i) {
        const Vec3 d = samples[idx[i]].cast<double>() - c;
        cov += w[i] * d * d.transpose();
    }
    eig.compute(cov);
    if (eig.info() != Eigen::Success) return false;
    const Vec3 ev = eig.eigenvalues();
    return ev[1] > 1e-12 * ev[2];  // collinear samples: no plane
}

// Two sheets: the largest gap between the samples' sorted offsets along the plane's normal is
// wider than this share of the neighbourhood's radius, with at least kSheetSamples on each side.
constexpr double kSheetGap = 0.25;
constexpr size_t kSheetSamples = 5;

}  // namespace

bool SampleSurface::project(const Vec3& p, Vec3& out, Vec3* normal, const Vec3* side) const {
    out = p;
    std::vector<uint32_t> idx;
    std::vector<double> d2;
    index_.knn(p, k_, idx, d2);
    if (idx.size() < 3) return false;
    const double h2 = d2.back();
    if (!(h2 > 0.0)) return false;
    std::vector<double> w(idx.size());
    for (size_t i = 0; i < idx.size(); ++i) w[i] = std::exp(-d2[i] / h2);
    Vec3 c;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
    if (!weighted_plane(samples_, idx, w, c, eig)) return false;
    if (side && side->squaredNorm() > 0.0 && idx.size() >= 2 * kSheetSamples) {
        const Vec3 n0 = eig.eigenvectors().col(0);
        std::vector<std::pair<double, size_t>> z(idx.size());
        for (size_t i = 0; i < idx.size(); ++i) z[i] = {n0.dot(samples_[idx[i]].cast<double>() - c), i};
        std::sort(z.begin(), z.end());
        size_t cut = 0;
        double gap = 0.0;
        for (size_t i = kSheetSamples; i + kSheetSamples <= z.size(); ++i)
            if (z[i].first - z[i - 1].first > gap) {
                gap = z[i].first - z[i - 1].first;
                cut = i;
            }
        if (cut > 0 && gap > kSheetGap * std::sqrt(h2)) {
            // The sheet farther along `side`: the upper group when n0 agrees with it.
            const bool upper = n0.dot(*side) > 0.0;
            std::vector<uint32_t> keep_idx;
            std::vector<double> keep_w;
            for (size_t k = upper ? cut : 0; k < (upper ? z.size() : cut); ++k) {
                keep_idx.push_back(idx[z[k].second]);
                keep_w.push_back(w[z[k].second]);
            }
            Vec3 c2;
            Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig2;
            if (weighted_plane(samples_, keep_idx, keep_w, c2, eig2)) {
                idx.swap(keep_idx);
                w.swap(keep_w);
                c = c2;
                eig = eig2;
            }
        }
    }
    const Vec3 n = eig.eigenvectors().col(0);
    out = p - n.dot(p - c) * n;
    if (normal) *normal = n;
    // Second step: a weighted quadratic height field over the plane, z = a x^2 + b xy + c y^2 +
    // d x + e y + f in a frame centred at the projection, so curvature does not bias the result
    // inwards (a plane through the samples' centroid lies inside a convex surface).
    const Vec3 t1 = eig.eigenvectors().col(2), t2 = n.cross(t1);
    const double h = std::sqrt(h2);
    Eigen::Matrix<double, 6, 6> ata = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> atb = Eigen::Matrix<double, 6, 1>::Zero();
    for (size_t i = 0; i < idx.size(); ++i) {
        const Vec3 d = (samples_[idx[i]].cast<double>() - out) / h;
        const double x = d.dot(t1), y = d.dot(t2), z = d.dot(n);
        Eigen::Matrix<double, 6, 1> row;
        row << x * x, x * y, y * y, x, y, 1.0;
        ata += w[i] * row * row.transpose();
        atb += w[i] * z * row;
    }
    if (idx.size() < 10) return true;
    ata.diagonal().array() += 1e-6 * ata.trace();  // keeps near-collinear neighbourhoods well posed
    const Eigen::Matrix<double, 6, 1> coef = ata.ldlt().solve(atb);
    const double offset = coef[5];
    if (std::isfinite(offset) && std::abs(offset) < 0.5) out += offset * h * n;
    return true;
}

Vec3 quad_normal(const std::vector<Vec3>& v, const Quad& q) {
    const Vec3 n = (v[size_t(q[2])] - v[size_t(q[0])]).cross(v[size_t(q[3])] - v[size_t(q[1])]);
    const double len = n.norm();
    return len > 0.0 ? Vec3(n / len) : Vec3::Zero();
}

double min_corner_sine(const std::vector<Vec3>& v, const Quad& q) { return min_corner_sine(v, q, quad_normal(v, q)); }

double min_corner_sine(const std::vector<Vec3>& v, const Quad& q, const Vec3& n) {
    if (n.isZero()) return -1.0;
    double worst = 1.0;
    for (int k = 0; k < 4; ++k) {
        const Vec3& p = v[size_t(q[size_t(k)])];
        const Vec3 e_next = v[size_t(q[size_t((k + 1) % 4)])] - p;
        const Vec3 e_prev = v[size_t(q[size_t((k + 3) % 4)])] - p;
        const double l = e_next.norm() * e_prev.norm();
        const double s = l > 0.0 ? e_next.cross(e_prev).dot(n) / l : -1.0;
        worst = std::min(worst, s);
    }
    return worst;
}

int64_t move_without_folding(Mesh& mesh, const std::vector<Vec3>& target) {
    const std::vector<Vec3> old = mesh.vertices;
    const size_t nf = mesh.quads.size();
    std::vector<double> old_sine(nf);
    std::vector<Vec3> old_normal(nf);
    for (size_t f = 0; f < nf; ++f) {
        old_sine[f] = min_corner_sine(old, mesh.quads[f]);
        old_normal[f] = quad_normal(old, mesh.quads[f]);
    }
    mesh.vertices = target;
    std::vector<uint8_t> kept(old.size(), 0);
    int64_t reverted = 0;
    for (bool changed = true; changed;) {
        changed = false;
        for (size_t f = 0; f < nf; ++f) {
            if (!(old_sine[f] > 0.0)) continue;  // already reflex or folded: free to improve
            const Quad& q = mesh.quads[f];
            const double s = min_corner_sine(mesh.vertices, q);
            const bool folded = !(quad_normal(mesh.vertices, q).dot(old_normal[f]) > 0.0);
            const bool worse = old_sine[f] >= kBadCornerSine ? s < kBadCornerSine : s <= 0.0;
            if (!folded && !worse) continue;
            for (int32_t v : q) {
                if (kept[size_t(v)]) continue;
                kept[size_t(v)] = 1;
                ++reverted;
                if (mesh.vertices[size_t(v)] != old[size_t(v)]) changed = true;
                mesh.vertices[size_t(v)] = old[size_t(v)];
            }
        }
    }
    return reverted;
}

SmoothingStats smooth_constrained(Mesh& mesh, const SampleSurface& surface, const std::vector<Box3>& bounds,
                                  const SmoothingOptions& options, Progress* progress) {
    SmoothingStats stats;
    if (options.iterations <= 0 || mesh.quads.empty()) return stats;
    const Adjacency adj(mesh);
    const size_t nv = mesh.vertices.size();
    const FixedCandidates distance(surface.samples(), mesh, 8);
    double current = distance.mean(mesh);
    // The rounds are judged on fixed candidate faces; the result is judged at the end on the
    // measure the benchmarks report (surface_distance), on at most kFinalCheckSamples samples.
    const std::vector<Vec3f> check = even_subsample(surface.samples(), kFinalCheckSamples);
    const Mesh original = mesh;
    std::vector<Vec3> shift(nv), target(nv), side(nv);
    std::vector<uint8_t> poor(nv);
    for (int it = 0; it < options.iterations; ++it) {
        const std::vector<Vec3>& v = mesh.vertices;
        // Tangential relaxation: towards the centroid of the edge neighbours, in the tangent plane.
        for (size_t i = 0; i < nv; ++i) {
            shift[i] = Vec3::Zero();
            const int64_t b = adj.nbr_start[i], e = adj.nbr_start[i + 1];
            if (b == e) continue;
            Vec3 centroid = Vec3::Zero();
            for (int64_t j = b; j < e; ++j) centroid += v[size_t(adj.nbrs[size_t(j)])];
            centroid /= double(e - b);
            Vec3 n = Vec3::Zero();
            for (int64_t j = adj.face_start[i]; j < adj.face_start[i + 1]; ++j) {
                const Quad& q = mesh.quads[size_t(adj.faces[size_t(j)])];
                n += (v[size_t(q[2])] - v[size_t(q[0])]).cross(v[size_t(q[3])] - v[size_t(q[1])]);
            }
            Vec3 d = centroid - v[i];
            if (n.norm() > 0.0) {
                n.normalize();
                d -= n.dot(d) * n;
            }
            shift[i] = d;
            side[i] = n;
        }
        // Vertices of poorly shaped faces (a corner off by more than 30 degrees from straight/flat).
        std::fill(poor.begin(), poor.end(), 0);
        for (const Quad& q : mesh.quads)
            if (min_corner_sine(v, q) < 0.5)
                for (int32_t i : q) poor[size_t(i)] = 1;
        // Tried in turn until one does not move the surface away from the samples (their mean
        // distance): every vertex relaxed, the poorly shaped ones only, half as far, none (the
        // projection onto the samples alone). Nothing acceptable: stop.
        struct Trial { bool all; double scale; };
        const Trial trials[] = {{true, options.step}, {false, options.step}, {false, 0.5 * options.step}, {false, 0.0}};
        bool accepted = false, converged = false;
        for (const Trial& t : trials) {
            for (size_t i = 0; i < nv; ++i) {
                const double s = (t.all || poor[i]) ? t.scale : 0.0;
                Vec3 projected;
                surface.project(v[i] + s * shift[i], projected, nullptr, options.own_sheet ? &side[i] : nullptr);
                if (i < bounds.size() && !bounds[i].isEmpty())
                    projected = projected.cwiseMax(bounds[i].min()).cwiseMin(bounds[i].max());
                target[i] = projected.allFinite() ? projected : v[i];
            }
            Mesh trial = mesh;
            const int64_t reverted = move_without_folding(trial, target);
            const double mean = distance.mean(trial);
            if (mean <= current) {
                mesh.vertices = std::move(trial.vertices);
                converged = t.scale == 0.0 && mean > current * (1.0 - 1e-4);  // projection alone, no gain
                current = mean;
                stats.reverted += reverted;
                accepted = true;
                break;
            }
        }
        if (progress) progress->update(double(it + 1) / double(options.iterations));
        if (!accepted) break;
        if (converged) {
            ++stats.rounds;
            break;
        }
        ++stats.rounds;
    }
    // No pair of faces intersects that did not before (issue 23): their vertices go back first, so
    // the distance check below judges the rounds as kept.
    if (stats.rounds > 0 && options.no_new_intersections) revert_new_intersections(mesh, original.vertices);
    if (stats.rounds > 0 && surface_distance(check, mesh).mean > surface_distance(check, original).mean) {
        mesh = original;
        stats.rounds = 0;
        stats.undone = true;
    }
    return stats;
}

std::vector<Box3> sample_bounds(const std::vector<Vec3f>& points, const KdTree& tree, const Mesh& mesh) {
    std::vector<Box3> boxes(mesh.vertices.size());  // default-constructed boxes are empty
    const size_t leaves = std::min(tree.leaves.size(), boxes.size());
    for (size_t i = 0; i < leaves; ++i) {
        const KdNode& node = tree.nodes[size_t(tree.leaves[i])];
        for (int64_t s = node.begin; s < node.end; ++s) boxes[i].extend(points[size_t(s)].cast<double>());
    }
    if (leaves < boxes.size()) {
        const Adjacency adj(mesh);
        for (int pass = 0; pass < 2; ++pass)
            for (size_t i = leaves; i < boxes.size(); ++i)
                for (int64_t j = adj.nbr_start[i]; j < adj.nbr_start[i + 1]; ++j) {
                    const Box3& nb = boxes[size_t(adj.nbrs[size_t(j)])];
                    if (!nb.isEmpty()) boxes[i].extend(nb);
                }
    }
    return boxes;
}

double point_triangle_distance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
    return (p - closest_on_triangle(p, a, b, c)).norm();
}

double region_distance(const std::vector<Vec3f>& all, const std::vector<uint32_t>& samples, const Mesh& m,
                       const std::vector<int32_t>& faces) {
    if (samples.empty()) return 0.0;
    const auto& v = m.vertices;
    double sum = 0.0;
    for (uint32_t s : samples) {
        const Vec3 p = all[s].cast<double>();
        double best = HUGE_VAL;
        for (int32_t f : faces) {
            const Quad& q = m.quads[size_t(f)];
            best = std::min({best, point_triangle_distance(p, v[size_t(q[0])], v[size_t(q[1])], v[size_t(q[2])]),
                             point_triangle_distance(p, v[size_t(q[0])], v[size_t(q[2])], v[size_t(q[3])])});
        }
        sum += best;
    }
    return sum / double(samples.size());
}

std::vector<Vec3f> even_subsample(const std::vector<Vec3f>& samples, size_t most) {
    if (samples.size() <= most || most == 0) return samples;
    std::vector<Vec3f> out;
    for (size_t i = 0, stride = (samples.size() + most - 1) / most; i < samples.size(); i += stride) out.push_back(samples[i]);
    return out;
}

SurfaceDistance surface_distance(const std::vector<Vec3f>& samples, const Mesh& mesh, int candidates) {
    SurfaceDistance out;
    if (samples.empty() || mesh.quads.empty()) return out;
    std::vector<Vec3> centres(mesh.quads.size());
    const auto& v = mesh.vertices;
    for (size_t f = 0; f < centres.size(); ++f) {
        const Quad& q = mesh.quads[f];
        centres[f] = 0.25 * (v[size_t(q[0])] + v[size_t(q[1])] + v[size_t(q[2])] + v[size_t(q[3])]);
    }
    const NearestNeighbors index(centres);
    std::vector<uint32_t> idx;
    std::vector<double> d2;
    double sum = 0.0;
    for (const Vec3f& sf : samples) {
        const Vec3 s = sf.cast<double>();
        index.knn(s, candidates, idx, d2);
        double best = HUGE_VAL;
        for (uint32_t f : idx) {
            const Quad& q = mesh.quads[f];
            const Vec3 &a = v[size_t(q[0])], &b = v[size_t(q[1])], &c = v[size_t(q[2])], &d = v[size_t(q[3])];
            best = std::min({best, point_triangle_distance(s, a, b, c), point_triangle_distance(s, a, c, d)});
        }
        sum += best;
        out.max = std::max(out.max, best);
    }
    out.mean = sum / double(samples.size());
    return out;
}

}  // namespace scanquad
