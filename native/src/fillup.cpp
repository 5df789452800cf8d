#include "fillup.h"

#include <Eigen/Geometry>

#include "exceptions.h"
#include "knn.h"
#include "surface_graph.h"
#include "face_grid.h"
#include "union_find.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>
#include <queue>
#include <unordered_map>
#include <unordered_set>

namespace scanquad {

double fillup_phi(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& p3) {
    const double en = (p0 - p3).norm();
    const double perimeter = (p1 - p0).norm() + (p2 - p1).norm() + (p3 - p2).norm() + en;
    if (!(perimeter > 0.0)) return 1.0;
    return 4.0 * std::abs(en / perimeter - 0.25);
}

double fillup_theta(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& p3) {
    const Vec3 el = p1 - p0, er = p2 - p3;
    const double ll = el.norm(), lr = er.norm();
    if (!(ll > 0.0) || !(lr > 0.0)) return 1.0;
    return (el.dot(er) / (ll * lr) - 1.0) / -2.0;
}

double fillup_objective(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& p3, const FillUpOptions& o) {
    return o.weight_phi * fillup_phi(p0, p1, p2, p3) + o.weight_theta * fillup_theta(p0, p1, p2, p3);
}

namespace {

uint64_t edge_key(int32_t a, int32_t b) {
    const uint32_t lo = uint32_t(std::min(a, b)), hi = uint32_t(std::max(a, b));
    return (uint64_t(hi) << 32) | lo;
}

// Open half-edges as doubly linked cycles, one cycle per loop.
class Filler {
public:
    Filler(Mesh& mesh, const std::vector<BoundaryLoop>& loops, const FillUpOptions& options, Progress* progress)
        : mesh_(mesh), options_(options), progress_(progress) {
        edges_.reserve(2 * 4 * mesh.quads.size());
        for (const Quad& q : mesh.quads)
            for (int k = 0; k < 4; ++k) edges_.insert(edge_key(q[size_t(k)], q[size_t((k + 1) % 4)]));
        on_boundary_.assign(mesh.vertices.size(), 0);
        for (const BoundaryLoop& loop : loops) {
            const int32_t first = int32_t(from_.size()), n = int32_t(loop.size());
            for (int32_t k = 0; k < n; ++k) {
                from_.push_back(loop[size_t(k)].from);
                face_.push_back(loop[size_t(k)].face);
                next_.push_back(first + (k + 1) % n);
                prev_.push_back(first + (k + n - 1) % n);
                loop_.push_back(int32_t(loop_size_.size()));
                colour_.push_back(uint8_t(k & 1));
                ++on_boundary_[size_t(loop[size_t(k)].from)];
            }
            loop_size_.push_back(n);
            loop_start_.push_back(first);
            if (n % 2 != 0) even_loops_ = false;
        }
        alive_.assign(from_.size(), 1);
        stamp_.assign(from_.size(), 0);
        if (options.adjacency) {
            // Each loop's piece (connected component of the quads): a merge of two pieces adds no handle.
            UnionFind<int32_t> pieces(mesh.vertices.size());
            for (const Quad& q : mesh.quads)
                for (int k = 1; k < 4; ++k) pieces.unite(q[0], q[size_t(k)]);
            for (size_t loop = 0; loop < loop_start_.size(); ++loop)
                loop_piece_.push_back(loop_size_[loop] > 0 ? pieces.find(from_[size_t(loop_start_[loop])]) : -1);
            piece_root_.resize(mesh.vertices.size());
            std::iota(piece_root_.begin(), piece_root_.end(), 0);
            out_of_.assign(mesh.vertices.size(), -1);
            for (int32_t h = 0; h < int32_t(from_.size()); ++h) out_of_[size_t(from_[size_t(h)])] = h;
        }
        open_ = int64_t(from_.size());
        initial_open_ = std::max<int64_t>(1, open_);
        double total = 0.0;
        for (const Quad& q : mesh.quads)
            for (int k = 0; k < 4; ++k) total += (pos(q[size_t(k)]) - pos(q[size_t((k + 1) % 4)])).norm();
        if (!mesh.quads.empty() && total > 0.0) mean_edge_ = total / double(4 * mesh.quads.size());
        if (options.weight_data > 0.0 || options.bridges) {
            if (!options.samples || options.samples->empty())
                throw InvalidInput("the fill-up's data term and bridges need the samples (FillUpOptions::samples)");
            // The samples' index holds at most samples_per_vertex samples per mesh vertex (an even
            // stride): their spacing stays far below the leaf size the support tests compare with.
            const size_t most = std::max<size_t>(1024, size_t(std::max(1, options.samples_per_vertex)) * mesh.vertices.size());
            const size_t stride = std::max<size_t>(1, options.samples->size() / most);
            if (stride > 1) {
                for (size_t i = 0; i < options.samples->size(); i += stride) thinned_.push_back((*options.samples)[i]);
                sample_points_ = &thinned_;
            } else {
                sample_points_ = options.samples;
            }
            samples_ = std::make_unique<NearestNeighbors>(*sample_points_);
        }
        if (samples_ || options.adjacency) init_spacing();
        // Bridges need the loops' two-colouring (every loop even), which splits keep exactly.
        // Along the surface, the bridges are those of add_surface_bridges alone.
        bridges_ = options.bridges && even_loops_ && !options.adjacency;
        if (bridges_) {
            const double cell = options.bridge_max_gap * mean_edge_;
            open_grid_ = CellGrid(cell);
            for (int32_t h = 0; h < int32_t(from_.size()); ++h) open_grid_.insert(mid(h), h);
        }
        // The faces by centre: the bridges' clearance, and along the surface the intersection test.
        indexed_faces_ = bridges_ || options.adjacency;
        if (indexed_faces_) faces_ = FaceGrid(mesh, options.bridge_max_gap * mean_edge_);
    }

    FillUpStats run() {
        // SPEC: relax the filters in steps, then fall back; never fail. A relaxed level places one
        // quad only, then the strict filters apply again; past a budget of such steps (a
        // pathological cloud) the relaxed level stays, to keep the fill-up near-linear.
        // With adjacency, the levels along the surface come first, and surface bridges before the
        // paper's levels.
        const int start = options_.adjacency ? kSurface : kStrict;
        int level = start;
        int64_t relaxed_steps = 0;
        for (;;) {
            close_small_loops();
            if (open_ == 0) break;
            seed(level);
            const bool one_step = level > start && relaxed_steps < kRelaxedStepBudget;
            const int64_t closed = drain(level, one_step ? 1 : std::numeric_limits<int64_t>::max());
            if (open_ == 0) break;
            if (closed > 0 && level > start) {
                ++relaxed_steps;
                if (level >= kStrict) {
                    ++stats_.relaxed;
                    if (options_.adjacency) stats_.surface_relaxed += closed;
                }
                if (one_step) level = start;
                continue;
            }
            if (level == kSurface && (add_surface_bridges(level, false) > 0 || fan_small_loops())) {
                level = start;
                continue;
            }
            if (level < kAnything) {
                ++level;
                continue;
            }
            close_small_loops();
            if (open_ == 0) break;
            split_remaining_loops();
        }
        return stats_;
    }

private:
    struct Entry {
        double cost;
        int32_t h;
        uint32_t stamp;
        bool operator>(const Entry& o) const { return cost != o.cost ? cost > o.cost : h > o.h; }
    };

    // Filter levels: the paper's distinct-tiles filter, then any triple that keeps the mesh
    // manifold. (A fold test on the neighbours' normals was tried as a level between them: on
    // five real and synthetic clouds it raised the share of long fill quads, so it is not used.)
    // With adjacency, a level comes first where the new edge joins leaves at most two steps apart
    // along the surface; the quads of adjacent leaves, and among them those over three distinct
    // tiles (the paper's filter), come first (kNotAdjacent, kNotDistinct). Then a level with the
    // same tests of shape but any new edge up to kCleanReach local sizes long (kClean), before the
    // paper's levels.
    static constexpr int kSurface = 0, kClean = 1, kStrict = 2, kAnything = 3;
    static constexpr int64_t kRelaxedStepBudget = 256;
    static constexpr double kNotAdjacent = 2.0, kNotDistinct = 1.0;  // the objective is below 1
    static constexpr double kCleanReach = 2.5;
    static constexpr int64_t kFanLoop = 16;
    static constexpr double kMostOpen = M_PI * 205.0 / 180.0;  // the widest open angle a quad's corner may fill

    int32_t to(int32_t h) const { return from_[size_t(next_[size_t(h)])]; }
    const Vec3& pos(int32_t v) const { return mesh_.vertices[size_t(v)]; }
    Vec3 mid(int32_t h) const { return 0.5 * (pos(from_[size_t(h)]) + pos(to(h))); }
    Vec3 centre(const Quad& q) const { return 0.25 * (pos(q[0]) + pos(q[1]) + pos(q[2]) + pos(q[3])); }

    // The quad closing the triple centred on open half-edge h, or a negative cost if not allowed.
    // `shape` (when given) receives the paper's objective alone, without the size and data terms.
    double evaluate(int32_t h, int level, bool* unsupported = nullptr, double* shape = nullptr) const {
        if (!alive_[size_t(h)] || loop_size_[size_t(loop_[size_t(h)])] < 6) return -1.0;
        const int32_t l = prev_[size_t(h)], r = next_[size_t(h)];
        const int32_t p0 = from_[size_t(l)], p1 = from_[size_t(h)], p2 = from_[size_t(r)], p3 = to(r);
        const bool distinct = face_[size_t(l)] != face_[size_t(h)] && face_[size_t(h)] != face_[size_t(r)] &&
                              face_[size_t(l)] != face_[size_t(r)];
        if (level == kStrict && !distinct) return -1.0;
        if (p0 == p3 || p0 == p1 || p0 == p2 || p3 == p1 || p3 == p2 || p1 == p2) return -1.0;
        // p1 and p2 become inner vertices: they must not lie on any other stretch of boundary.
        if (on_boundary_[size_t(p1)] != 1 || on_boundary_[size_t(p2)] != 1) return -1.0;
        if (edges_.count(edge_key(p0, p3))) return -1.0;  // the new edge would be a third face's
        double penalty = 0.0;
        if (level <= kClean) {
            const bool adjacent = options_.adjacency->adjacent(p0, p3);
            if (level == kSurface && !adjacent && !two_steps(p0, p3)) return -1.0;
            if (level == kClean && !((pos(p0) - pos(p3)).norm() <= kCleanReach * local_size(p0, p1, p2, p3)))
                return -1.0;
            // The quad p0 p3 p2 p1 faces as the three faces it closes on (no fold over them), and
            // is not twisted (at most one corner reflex: concave, not a bow-tie).
            const Vec3 &a = pos(p0), &b = pos(p3), &c = pos(p2), &d = pos(p1);
            const Vec3 n = (c - a).cross(d - b);
            for (int32_t e : {l, h, r})
                if (!(n.dot(face_normal(face_[size_t(e)])) > 0.0)) return -1.0;
            if (reflex_corners(a, b, c, d, n) > 1) return -1.0;
            // The new edge leaves p0 and p3 into the open region (not across the faces about them),
            // and the open angles at p1 and p2, which the quad's corners fill, are at most a little
            // reflex (a flat corner closes a stretch with one convex corner, as the paper's does).
            if (!in_open_angle(prev_[size_t(l)], p3) || !in_open_angle(r, p0)) return -1.0;
            if (!(open_angle(l) < kMostOpen) || !(open_angle(h) < kMostOpen)) return -1.0;
            penalty = (adjacent ? 0.0 : kNotAdjacent) + (distinct ? 0.0 : kNotDistinct);
        }
        double cost = fillup_objective(pos(p0), pos(p1), pos(p2), pos(p3), options_);
        if (shape) *shape = cost;
        cost += penalty;
        if (options_.weight_size > 0.0)
            cost += options_.weight_size * std::max(0.0, (pos(p0) - pos(p3)).norm() / mean_edge_ - 1.0);
        if (samples_) {
            const double excess = data_excess(p0, p1, p2, p3);
            if (unsupported) *unsupported = excess > 0.0;
            if (excess > 0.0) cost += options_.weight_data * (1.0 + excess);  // after every supported quad
        }
        return cost;
    }

    // Mean length of the edges at each vertex of the initial quads: the local leaf size.
    void init_spacing() {
        std::vector<double> sum(mesh_.vertices.size(), 0.0);
        std::vector<int32_t> count(mesh_.vertices.size(), 0);
        double total = 0.0;
        int64_t edges = 0;
        for (const Quad& q : mesh_.quads)
            for (int k = 0; k < 4; ++k) {
                const int32_t a = q[size_t(k)], b = q[size_t((k + 1) % 4)];
                const double len = (pos(a) - pos(b)).norm();
                sum[size_t(a)] += len;
                sum[size_t(b)] += len;
                ++count[size_t(a)];
                ++count[size_t(b)];
                total += 2.0 * len;
                edges += 2;
            }
        const double mean = edges ? total / double(edges) : 1.0;
        spacing_.resize(mesh_.vertices.size());
        for (size_t v = 0; v < spacing_.size(); ++v)
            spacing_[v] = count[v] && sum[v] > 0.0 ? sum[v] / count[v] : (mean > 0.0 ? mean : 1.0);
    }

    double sample_distance(const Vec3& p) const {
        samples_->knn(p, 1, knn_idx_, knn_d2_);
        return knn_d2_.empty() ? std::numeric_limits<double>::infinity() : std::sqrt(knn_d2_[0]);
    }

    double local_size(int32_t a, int32_t b, int32_t c, int32_t d) const {
        return 0.25 * (spacing_[size_t(a)] + spacing_[size_t(b)] + spacing_[size_t(c)] + spacing_[size_t(d)]);
    }

    // |cos| of the angle between the quad a b c d (cross of its diagonals) and the samples' plane
    // about its centre (least-squares normal of the nearest samples): 1 tangent, 0 across them.
    double sample_alignment(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) const {
        const Vec3 n = (c - a).cross(d - b);
        const double len = n.norm();
        if (!(len > 0.0)) return 0.0;
        const Vec3 s = samples_normal(0.25 * (a + b + c + d));
        return s.isZero() ? 1.0 : std::abs(s.dot(n / len));
    }

    // Least-squares normal of the normal_neighbors samples nearest to p; zero when too few.
    Vec3 samples_normal(const Vec3& p) const {
        samples_->knn(p, options_.normal_neighbors, knn_idx_, knn_d2_);
        if (knn_idx_.size() < 3) return Vec3::Zero();
        Vec3 mean = Vec3::Zero();
        for (uint32_t i : knn_idx_) mean += (*sample_points_)[i].cast<double>();
        mean /= double(knn_idx_.size());
        Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
        for (uint32_t i : knn_idx_) {
            const Vec3 q = (*sample_points_)[i].cast<double>() - mean;
            cov += q * q.transpose();
        }
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
        eig.computeDirect(cov);  // closed form: the 3 by 3 case needs no iterations
        return eig.eigenvectors().col(0);
    }

    // The data term of the quad p0 p1 p2 p3 closed by the new edge p3-p0: how far beyond
    // support_ratio local leaf sizes its centre or its new edge's midpoint lies from every sample,
    // plus how far below min_alignment it is tilted against the samples' plane (a quad across a
    // tube stands crosswise to the tube's wall). Positive: the quad spans empty space.
    double data_excess(int32_t p0, int32_t p1, int32_t p2, int32_t p3) const {
        const double h = local_size(p0, p1, p2, p3);
        const double d = std::max(sample_distance(0.25 * (pos(p0) + pos(p1) + pos(p2) + pos(p3))),
                                  sample_distance(0.5 * (pos(p0) + pos(p3))));
        const double far = std::max(0.0, d / h - options_.support_ratio);
        const double tilted = std::max(0.0, options_.min_alignment - sample_alignment(pos(p0), pos(p3), pos(p2), pos(p1)));
        return far + tilted;
    }

    void push(int32_t h, int level) {
        const double cost = evaluate(h, level);
        if (cost >= 0.0) queue_.push({cost, h, stamp_[size_t(h)]});
    }

    void seed(int level) {
        queue_ = {};
        for (int32_t h = 0; h < int32_t(from_.size()); ++h)
            if (alive_[size_t(h)]) push(h, level);
    }

    // Closes quads from the queue until it is empty or `max_closures` were placed; returns how many.
    int64_t drain(int level, int64_t max_closures) {
        int64_t closures = 0;
        while (!queue_.empty() && open_ > 0 && closures < max_closures) {
            const Entry e = queue_.top();
            queue_.pop();
            if (!alive_[size_t(e.h)] || stamp_[size_t(e.h)] != e.stamp) continue;  // lazy invalidation
            bool unsupported = false;
            double shape = 0.0;
            const double cost = evaluate(e.h, level, &unsupported, &shape);
            if (cost < 0.0) continue;  // an edge appeared since it was queued
            if (bridges_ && level >= kStrict && options_.bridge_meet > 0.0 && merges_left() && meeting_bridge(e.h, level)) {
                // The quad would run into another loop: the two were joined instead.
                queue_.push(e);
                continue;
            }
            // Triggered by the shape alone: the size term marks wide quads, not a missing handle, and
            // searching at each of them took the quality preset's fill-up from 0.1 s to 7.9 s at 1.4M points.
            if ((unsupported || shape > options_.bridge_trigger) && bridges_ && level >= kStrict &&
                stats_.quads_added >= next_bridge_search_) {
                // Out of well-formed, data-supported quads: a handle (or a second loop) may be missing.
                // Merging two loops adds a handle: only where the data leave no supported quad.
                const bool merge = (unsupported || options_.merge_on_cost) && merges_left();
                if (add_best_bridge(level, merge)) {
                    queue_.push(e);  // still a candidate; re-checked when popped again
                    next_bridge_search_ = stats_.quads_added + 1;  // first the dead ends the bridge made
                    continue;
                }
                next_bridge_search_ = stats_.quads_added + 1 + open_ / 64;
            }
            // Along the surface, a quad may not meet a face (issue 23); queued again when its edges change.
            if (options_.adjacency && level < kAnything && meets_faces(triple_quad(e.h))) continue;
            if (unsupported) ++stats_.unsupported;
            ++closures;
            const int32_t l = close_triple(e.h);
            const int32_t loop = loop_[size_t(l)];
            if (loop_size_[size_t(loop)] == 4) {
                close_loop(l);
                continue;
            }
            for (int32_t h : {prev_[size_t(l)], l, next_[size_t(l)]}) {
                ++stamp_[size_t(h)];
                push(h, level);
            }
            if (progress_ && (stats_.quads_added & 255) == 0)
                progress_->update(1.0 - double(open_) / double(initial_open_));
        }
        return closures;
    }

    // Adds the quad p0 p3 p2 p1 over half-edges l, h, r; l becomes the new open half-edge p0->p3.
    int32_t close_triple(int32_t h) {
        const int32_t l = prev_[size_t(h)], r = next_[size_t(h)], after = next_[size_t(r)];
        const int32_t p0 = from_[size_t(l)], p1 = from_[size_t(h)], p2 = from_[size_t(r)], p3 = from_[size_t(after)];
        const int32_t face = add_quad({p0, p3, p2, p1});
        face_[size_t(l)] = face;
        next_[size_t(l)] = after;
        prev_[size_t(after)] = l;
        alive_[size_t(h)] = alive_[size_t(r)] = 0;
        if (bridges_) {
            open_grid_.erase(h);
            open_grid_.erase(r);
        }
        if (!out_of_.empty()) out_of_[size_t(p1)] = out_of_[size_t(p2)] = -1;
        --on_boundary_[size_t(p1)];
        --on_boundary_[size_t(p2)];
        loop_size_[size_t(loop_[size_t(l)])] -= 2;
        loop_start_[size_t(loop_[size_t(l)])] = l;
        open_ -= 2;
        if (bridges_) open_grid_.insert(mid(l), l);
        return l;
    }

    // Outward normal, in the plane of its face, of open half-edge h.
    Vec3 open_normal(int32_t h) const {
        const Quad& q = mesh_.quads[size_t(face_[size_t(h)])];
        const Vec3 &a = pos(q[0]), &b = pos(q[1]), &c = pos(q[2]), &d = pos(q[3]);
        return edge_normal(pos(from_[size_t(h)]), pos(to(h)), 0.25 * (a + b + c + d), (c - a).cross(d - b));
    }

    // True when h2 lies within three half-edges of h1 along their loop, either way.
    bool within_three(int32_t h1, int32_t h2) const {
        int32_t f = h1, b = h1;
        for (int k = 0; k < 3; ++k) {
            f = next_[size_t(f)];
            b = prev_[size_t(b)];
            if (f == h2 || b == h2) return true;
        }
        return false;
    }

    // Cost of the bridge quad b a d c over open half-edges h1 = a->b and h2 = c->d, or a negative
    // value when it is not allowed: shape, facing, parity of the loops it leaves, data support.
    double bridge_cost(int32_t h1, int32_t h2) const {
        const int32_t a = from_[size_t(h1)], b = to(h1), c = from_[size_t(h2)], d = to(h2);
        if (a == b || a == c || a == d || b == c || b == d || c == d) return -1.0;
        for (int32_t v : {a, b, c, d})
            if (on_boundary_[size_t(v)] != 1) return -1.0;  // no bridges at pinched vertices
        if (loop_[size_t(h1)] == loop_[size_t(h2)]) {
            // Splits the loop into loops of gap and n - gap edges: both must be even (same colour)
            // and >= 4.
            if (colour_[size_t(h1)] != colour_[size_t(h2)] || within_three(h1, h2)) return -1.0;
        }
        if (edges_.count(edge_key(a, d)) || edges_.count(edge_key(c, b))) return -1.0;
        const Vec3 &pa = pos(a), &pb = pos(b), &pc = pos(c), &pd = pos(d);
        const double h = local_size(a, b, c, d);
        const Vec3 u = 0.5 * (pc + pd) - 0.5 * (pa + pb);
        const double gap_len = u.norm();
        if (!(gap_len > 0.0) || gap_len > options_.bridge_max_gap * h) return -1.0;
        if (open_normal(h1).dot(u) < options_.bridge_min_facing * gap_len) return -1.0;
        if (open_normal(h2).dot(-u) < options_.bridge_min_facing * gap_len) return -1.0;
        const Vec3 e1 = pb - pa, e2 = pd - pc;
        const double l1 = e1.norm(), l2 = e2.norm();
        if (!(l1 > 0.0) || !(l2 > 0.0) || e1.dot(e2) > -0.5 * l1 * l2) return -1.0;  // must run opposite
        const double limit = options_.bridge_support_ratio * h;
        const Vec3 mid_centre = 0.25 * (pa + pb + pc + pd);
        if (sample_distance(mid_centre) > limit || sample_distance(0.5 * (pa + pd)) > limit ||
            sample_distance(0.5 * (pb + pc)) > limit)
            return -1.0;  // no samples between the edges: empty space
        if (sample_alignment(pb, pa, pd, pc) < options_.min_alignment) return -1.0;  // not along the samples
        // The bridge continues the surface on both sides: its normal agrees with the faces of
        // both bridged edges (a bridge between two sheets that face each other, across a crease
        // or a narrow gap, stands crosswise to them).
        const Vec3 nb = (pd - pb).cross(pc - pa).normalized();
        if (face_normal(face_[size_t(h1)]).dot(nb) < options_.bridge_min_continuity ||
            face_normal(face_[size_t(h2)]).dot(nb) < options_.bridge_min_continuity)
            return -1.0;
        // The gap must be open: no face (a bridge next to this one, a strip of mesh) lies across it.
        const double clear = options_.bridge_clearance * h;
        faces_.centres_near(mid_centre, clear, near_faces_);
        if (!near_faces_.empty()) return -1.0;
        return ((pa - pd).norm() + (pb - pc).norm()) / (l1 + l2) + fillup_objective(pb, pa, pd, pc, options_);
    }

    Vec3 face_normal(int32_t f) const {
        const Quad& q = mesh_.quads[size_t(f)];
        const Vec3 n = (pos(q[2]) - pos(q[0])).cross(pos(q[3]) - pos(q[1]));
        const double len = n.norm();
        return len > 0.0 ? Vec3(n / len) : Vec3::Zero();
    }

    // Open half-edges other than h whose midpoints lie within `radius` of p.
    void open_near(const Vec3& p, double radius, int32_t h, std::vector<int32_t>& out) const {
        open_grid_.near(p, radius, out);
        size_t kept = 0;
        for (int32_t g : out)
            if (g != h && alive_[size_t(g)] && (mid(g) - p).squaredNorm() <= radius * radius) out[kept++] = g;
        out.resize(kept);
    }

    // Considers the bridges of h1 with the open half-edges about it; keeps the best in best*.
    void best_partner(int32_t h1, bool allow_merge, bool both_ways, double& best, int32_t& best1, int32_t& best2,
                      bool only_merge = false) const {
        const int32_t a = from_[size_t(h1)], b = to(h1);
        const double radius = options_.bridge_max_gap * 1.5 * std::max(spacing_[size_t(a)], spacing_[size_t(b)]);
        open_near(mid(h1), radius, h1, near_open_);
        for (int32_t h2 : near_open_) {
            if (!both_ways && h2 <= h1) continue;  // each pair once: the bridge is symmetric
            if (!allow_merge && loop_[size_t(h1)] != loop_[size_t(h2)]) continue;
            if (only_merge && loop_[size_t(h1)] == loop_[size_t(h2)]) continue;
            const double cost = bridge_cost(h1, h2);
            const int32_t lo = std::min(h1, h2), hi = std::max(h1, h2);
            if (cost >= 0.0 && (cost < best || (cost == best && (lo < best1 || (lo == best1 && hi < best2))))) {
                best = cost;
                best1 = lo;
                best2 = hi;
            }
        }
    }

    // Finds the best bridge over all open half-edges and adds it. Returns false if there is none.
    bool add_best_bridge(int level, bool allow_merge) {
        if (open_ < 8) return false;
        if (stats_.bridges_split + stats_.bridges_merged >= initial_open_) return false;  // a safety bound
        double best = std::numeric_limits<double>::infinity();
        int32_t best1 = -1, best2 = -1;
        for (size_t loop = 0; loop < loop_size_.size(); ++loop) {
            if (loop_size_[loop] <= 0) continue;
            int32_t h = loop_start_[loop];
            do {
                best_partner(h, allow_merge, false, best, best1, best2);
                h = next_[size_t(h)];
            } while (h != loop_start_[loop]);
        }
        if (best1 < 0) return false;
        add_bridge(best1, best2, level);
        return true;
    }

    bool merges_left() const { return options_.max_merges < 0 || stats_.bridges_merged < options_.max_merges; }

    // The quad closing the triple about h would run into another loop (an open half-edge of it
    // within bridge_meet local leaf sizes of its centre): adds the best bridge of the triple's
    // edges with that loop instead, if there is one.
    bool meeting_bridge(int32_t h, int level) {
        if (stats_.bridges_split + stats_.bridges_merged >= initial_open_) return false;  // a safety bound
        const int32_t l = prev_[size_t(h)], r = next_[size_t(h)];
        const int32_t p0 = from_[size_t(l)], p1 = from_[size_t(h)], p2 = from_[size_t(r)], p3 = to(r);
        const Vec3 c = 0.25 * (pos(p0) + pos(p1) + pos(p2) + pos(p3));
        const double hs = local_size(p0, p1, p2, p3);
        open_near(c, options_.bridge_meet * hs, h, near_open_);
        bool meets = false;
        for (int32_t g : near_open_)
            if (loop_[size_t(g)] != loop_[size_t(h)]) {
                meets = true;
                break;
            }
        if (!meets) return false;
        double best = std::numeric_limits<double>::infinity();
        int32_t best1 = -1, best2 = -1;
        for (int32_t x : {l, h, r}) best_partner(x, true, true, best, best1, best2, true);
        if (best1 < 0) return false;
        add_bridge(best1, best2, level);
        return true;
    }

    // The bridge quad b a d c: h1 becomes the open half-edge a->d, h2 becomes c->b.
    void add_bridge(int32_t h1, int32_t h2, int level) {
        const int32_t a = from_[size_t(h1)], b = to(h1), c = from_[size_t(h2)], d = to(h2);
        const int32_t n1 = next_[size_t(h1)], n2 = next_[size_t(h2)];
        if (loop_[size_t(h1)] != loop_[size_t(h2)] && colour_[size_t(h1)] != colour_[size_t(h2)]) {
            int32_t h = h2;  // a merge: recolour h2's loop so that the merged loop alternates
            do {
                colour_[size_t(h)] ^= 1;
                h = next_[size_t(h)];
            } while (h != h2);
        }
        const int32_t face = add_quad({b, a, d, c});
        face_[size_t(h1)] = face_[size_t(h2)] = face;
        next_[size_t(h1)] = n2;
        prev_[size_t(n2)] = h1;
        next_[size_t(h2)] = n1;
        prev_[size_t(n1)] = h2;
        const int32_t l1 = loop_[size_t(h1)], l2 = loop_[size_t(h2)];
        if (l1 == l2) {  // split: h1's cycle becomes a new loop
            const int32_t fresh = int32_t(loop_size_.size());
            if (!loop_piece_.empty()) loop_piece_.push_back(loop_piece_[size_t(l1)]);
            int64_t n = 0;
            int32_t h = h1;
            do {
                loop_[size_t(h)] = fresh;
                ++n;
                h = next_[size_t(h)];
            } while (h != h1);
            loop_size_.push_back(n);
            loop_start_.push_back(h1);
            loop_size_[size_t(l2)] -= n;
            loop_start_[size_t(l2)] = h2;
            ++stats_.bridges_split;
        } else {  // merge: one loop through both
            const int64_t n = loop_size_[size_t(l1)] + loop_size_[size_t(l2)];
            const bool two_pieces = !loop_piece_.empty() && piece(l1) != piece(l2);
            if (two_pieces) piece_root_[size_t(piece(l2))] = piece(l1);
            int32_t h = h1;
            do {
                loop_[size_t(h)] = l1;
                h = next_[size_t(h)];
            } while (h != h1);
            loop_size_[size_t(l1)] = n;
            loop_start_[size_t(l1)] = h1;
            loop_size_[size_t(l2)] = 0;
            ++(two_pieces ? stats_.pieces_joined : stats_.bridges_merged);
        }
        if (bridges_) {
            open_grid_.insert(mid(h1), h1);
            open_grid_.insert(mid(h2), h2);
        }
        for (int32_t e : {h1, h2}) {
            if (!alive_[size_t(e)] || loop_size_[size_t(loop_[size_t(e)])] != 4) continue;
            close_loop(e);
        }
        for (int32_t e : {prev_[size_t(h1)], h1, next_[size_t(h1)], prev_[size_t(h2)], h2, next_[size_t(h2)]}) {
            if (!alive_[size_t(e)]) continue;
            ++stamp_[size_t(e)];
            push(e, level);
        }
    }

    // The quad that closing the triple about open half-edge h adds (close_triple's).
    Quad triple_quad(int32_t h) const {
        const int32_t l = prev_[size_t(h)], r = next_[size_t(h)];
        return {from_[size_t(l)], to(r), from_[size_t(r)], from_[size_t(h)]};
    }

    bool meets_faces(const Quad& q) const { return faces_.meets(q); }

    // Corners of the quad a b c d (normal n) whose turn is against n.
    static int reflex_corners(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d, const Vec3& n) {
        const Vec3* p[4] = {&a, &b, &c, &d};
        int reflex = 0;
        for (int k = 0; k < 4; ++k)
            reflex += !((*p[(k + 1) % 4] - *p[k]).cross(*p[(k + 3) % 4] - *p[k]).dot(n) > 0.0);
        return reflex;
    }

    // At the vertex v where open half-edge `in` (u -> v) ends, the counter-clockwise angle (about
    // the normals of the two faces there) from u - v to `x` - v. The faces lie left of their open
    // half-edges, so the open region at v spans the angles from 0 to that of the next vertex.
    double angle_at(int32_t in, const Vec3& x) const {
        const int32_t out = next_[size_t(in)];
        const Vec3& v = pos(from_[size_t(out)]);
        const Vec3 n = face_normal(face_[size_t(in)]) + face_normal(face_[size_t(out)]);
        const Vec3 u = pos(from_[size_t(in)]) - v, w = x - v;
        const Vec3 uu = u - n * (u.dot(n) / std::max(n.squaredNorm(), 1e-300));
        const Vec3 ww = w - n * (w.dot(n) / std::max(n.squaredNorm(), 1e-300));
        const double angle = std::atan2(uu.cross(ww).dot(n), uu.dot(ww) * n.norm());
        return angle < 0.0 ? angle + 2.0 * M_PI : angle;
    }
    // The open angle at the vertex where `in` ends.
    double open_angle(int32_t in) const { return angle_at(in, pos(to(next_[size_t(in)]))); }
    // Whether vertex t lies strictly inside the open angle at the vertex where `in` ends.
    bool in_open_angle(int32_t in, int32_t t) const {
        const double a = angle_at(in, pos(t));
        return a > 0.0 && a < open_angle(in);
    }

    // Leaves a and b have a common neighbour (adjacency).
    bool two_steps(int32_t a, int32_t b) const {
        const LeafAdjacency& adj = *options_.adjacency;
        if (size_t(a) >= adj.graph.size()) return false;
        for (const int32_t* t = adj.graph.begin(size_t(a)); t != adj.graph.end(size_t(a)); ++t)
            if (adj.adjacent(*t, b)) return true;
        return false;
    }

    // The piece (root) of loop l, after the joins so far.
    int32_t piece(int32_t l) const {
        int32_t p = loop_piece_[size_t(l)];
        while (piece_root_[size_t(p)] != p) p = piece_root_[size_t(p)];
        return p;
    }

    // Cost of the bridge b a d c over open half-edges h1 = a->b and h2 = c->d along the surface
    // (a-d and c-b adjacent leaves), or a negative value when it is not allowed.
    double surface_bridge_cost(int32_t h1, int32_t h2) const {
        const int32_t a = from_[size_t(h1)], b = to(h1), c = from_[size_t(h2)], d = to(h2);
        if (a == b || a == c || a == d || b == c || b == d || c == d) return -1.0;
        for (int32_t v : {a, b, c, d})
            if (on_boundary_[size_t(v)] != 1) return -1.0;
        const int32_t l1 = loop_[size_t(h1)], l2 = loop_[size_t(h2)];
        if (l1 == l2 && (colour_[size_t(h1)] != colour_[size_t(h2)] || within_three(h1, h2))) return -1.0;
        if (l1 != l2 && piece(l1) == piece(l2) && !merges_left()) return -1.0;  // a handle the data do not show
        if (!options_.adjacency->adjacent(b, c)) return -1.0;
        if (edges_.count(edge_key(a, d)) || edges_.count(edge_key(c, b))) return -1.0;
        const Vec3 &pa = pos(a), &pb = pos(b), &pc = pos(c), &pd = pos(d);
        const Vec3 e1 = pb - pa, e2 = pd - pc;
        const double l1n = e1.norm(), l2n = e2.norm();
        if (!(l1n > 0.0) || !(l2n > 0.0) || !(e1.dot(e2) < 0.0)) return -1.0;  // must run opposite
        const Vec3 n = (pd - pb).cross(pc - pa);
        if (!(n.dot(face_normal(face_[size_t(h1)])) > 0.0) || !(n.dot(face_normal(face_[size_t(h2)])) > 0.0))
            return -1.0;  // twisted against the faces it continues
        if (reflex_corners(pb, pa, pd, pc, n) > 1) return -1.0;
        // Its new edges leave a, b, c and d into the open region.
        if (!in_open_angle(prev_[size_t(h1)], d) || !in_open_angle(h1, c) || !in_open_angle(prev_[size_t(h2)], b) ||
            !in_open_angle(h2, a))
            return -1.0;
        return ((pa - pd).norm() + (pb - pc).norm()) / (l1n + l2n) + fillup_objective(pb, pa, pd, pc, options_);
    }

    // Bridges along the surface (joins of two pieces first, then splits and, where the data show
    // handles, merges), best first: all that stay valid as they are added, or only the best one.
    // Needs loops of even length (their two-colouring). Returns how many were added.
    int64_t add_surface_bridges(int level, bool all) {
        if (!options_.adjacency || !even_loops_ || open_ < 8) return 0;
        struct Candidate {
            double cost;
            int32_t h1, h2;
            bool operator<(const Candidate& o) const {
                return cost != o.cost ? cost < o.cost : h1 != o.h1 ? h1 < o.h1 : h2 < o.h2;
            }
        };
        std::vector<Candidate> found;
        for (size_t loop = 0; loop < loop_size_.size(); ++loop) {
            if (loop_size_[loop] <= 0) continue;
            int32_t h1 = loop_start_[loop];
            do {
                const int32_t a = from_[size_t(h1)];
                if (size_t(a) < options_.adjacency->graph.size())  // not a fallback's centre (no leaf)
                    for (const int32_t* t = options_.adjacency->graph.begin(size_t(a)); t != options_.adjacency->graph.end(size_t(a)); ++t) {
                        const int32_t out = out_of_[size_t(*t)];  // d's outgoing open half-edge: h2 = c->d precedes it
                        if (out < 0 || !alive_[size_t(out)]) continue;
                        const int32_t h2 = prev_[size_t(out)];
                        if (h2 < h1) continue;  // each pair once: the bridge is symmetric
                        double cost = surface_bridge_cost(h1, h2);
                        if (cost < 0.0) continue;
                        if (loop_[size_t(h1)] != loop_[size_t(h2)] && piece(loop_[size_t(h1)]) != piece(loop_[size_t(h2)]))
                            cost -= 1e6;  // joins of pieces before anything else
                        found.push_back({cost, h1, h2});
                    }
                h1 = next_[size_t(h1)];
            } while (h1 != loop_start_[loop]);
        }
        std::sort(found.begin(), found.end());
        int64_t added = 0;
        for (const Candidate& c : found) {
            if (!alive_[size_t(c.h1)] || !alive_[size_t(c.h2)] || surface_bridge_cost(c.h1, c.h2) < 0.0) continue;
            const int32_t a = from_[size_t(c.h1)], b = to(c.h1), cc = from_[size_t(c.h2)], d = to(c.h2);
            if (meets_faces({b, a, d, cc})) continue;
            add_bridge(c.h1, c.h2, level);
            ++added;
            if (!all) break;
        }
        return added;
    }

    int32_t add_quad(const Quad& q) {
        mesh_.quads.push_back(q);
        for (int k = 0; k < 4; ++k) edges_.insert(edge_key(q[size_t(k)], q[size_t((k + 1) % 4)]));
        if (indexed_faces_) faces_.update(int32_t(mesh_.quads.size() - 1));
        ++stats_.quads_added;
        return int32_t(mesh_.quads.size() - 1);
    }

    std::vector<int32_t> loop_edges(int32_t start) const {
        std::vector<int32_t> hs{start};
        for (int32_t h = next_[size_t(start)]; h != start; h = next_[size_t(h)]) hs.push_back(h);
        return hs;
    }

    void retire(const std::vector<int32_t>& hs) {
        for (int32_t h : hs) {
            alive_[size_t(h)] = 0;
            if (bridges_) open_grid_.erase(h);
            if (!out_of_.empty() && out_of_[size_t(from_[size_t(h)])] == h) out_of_[size_t(from_[size_t(h)])] = -1;
            --on_boundary_[size_t(from_[size_t(h)])];
        }
        loop_size_[size_t(loop_[size_t(hs[0])])] = 0;
        open_ -= int64_t(hs.size());
    }

    // A loop of four open edges is closed by one last quad.
    void close_loop(int32_t start) {
        const std::vector<int32_t> hs = loop_edges(start);
        const int32_t v0 = from_[size_t(hs[0])], v1 = from_[size_t(hs[1])], v2 = from_[size_t(hs[2])],
                      v3 = from_[size_t(hs[3])];
        const bool distinct = v0 != v1 && v0 != v2 && v0 != v3 && v1 != v2 && v1 != v3 && v2 != v3;
        if (!distinct) {
            split_loop(hs);
            return;
        }
        retire(hs);
        add_quad({v0, v3, v2, v1});
    }

    void close_small_loops() {
        for (size_t loop = 0; loop < loop_size_.size(); ++loop)
            if (loop_size_[loop] == 4) close_loop(loop_start_[loop]);
    }

    // The fallback: one new vertex at the loop's centroid and a fan of quads, each over two open
    // edges (SPEC: keeps every guarantee; counted in the report).
    void split_loop(const std::vector<int32_t>& hs) {
        const size_t n = hs.size();
        Vec3 centre = Vec3::Zero();
        for (int32_t h : hs) centre += pos(from_[size_t(h)]);
        mesh_.vertices.push_back(centre / double(n));
        const int32_t c = int32_t(mesh_.vertices.size() - 1);
        on_boundary_.push_back(0);
        if (!out_of_.empty()) out_of_.push_back(-1);
        if (!spacing_.empty()) {
            double h = 0.0;
            for (int32_t e : hs) h += spacing_[size_t(from_[size_t(e)])];
            spacing_.push_back(h / double(n));
        }
        std::vector<int32_t> v(n);
        for (size_t k = 0; k < n; ++k) v[k] = from_[size_t(hs[k])];
        retire(hs);
        for (size_t k = 0; k < n; k += 2) add_quad({v[k], c, v[(k + 2) % n], v[k + 1]});
        ++stats_.split_vertices;
    }

    // Along the surface, where no quad and no bridge is left: each loop of at most kFanLoop edges
    // whose fan about its centroid is fold-free (every quad facing as the faces about the loop, none
    // twisted, its outer corners convex) is closed by that fan (a fan over an 8-loop makes a
    // regular vertex). Returns whether any was.
    bool fan_small_loops() {
        bool any = false;
        for (size_t loop = 0; loop < loop_size_.size(); ++loop) {
            if (loop_size_[loop] < 6 || loop_size_[loop] > kFanLoop) continue;
            const std::vector<int32_t> hs = loop_edges(loop_start_[loop]);
            const size_t n = hs.size();
            Vec3 centre = Vec3::Zero(), normal = Vec3::Zero();
            bool pinched = false;
            for (int32_t h : hs) {
                centre += pos(from_[size_t(h)]);
                normal += face_normal(face_[size_t(h)]);
                pinched = pinched || on_boundary_[size_t(from_[size_t(h)])] != 1;
            }
            if (pinched) continue;
            centre /= double(n);
            // Of the two fans (spokes at the even or the odd corners), the one whose outer corners
            // (open angles the quads fill) are widest below a half turn... the smallest largest.
            int best = -1;
            double best_worst = M_PI;
            for (int parity = 0; parity < 2; ++parity) {
                double worst = 0.0;
                bool ok = true;
                for (size_t k = size_t(parity); k < n + size_t(parity) && ok; k += 2) {
                    const int32_t a = from_[size_t(hs[k % n])], b = from_[size_t(hs[(k + 1) % n])],
                                  d = from_[size_t(hs[(k + 2) % n])];
                    const Vec3 &pa = pos(a), &pb = pos(b), &pd = pos(d);
                    // The quad a c d b (as added): facing, not twisted.
                    const Vec3 nq = (pd - pa).cross(pb - centre);
                    ok = nq.dot(normal) > 0.0 && reflex_corners(pa, centre, pd, pb, nq) <= 1;
                    const double outer = open_angle(hs[k % n]);  // at b, between a and d
                    ok = ok && outer < M_PI;
                    worst = std::max(worst, outer);
                }
                if (ok && worst < best_worst) {
                    best_worst = worst;
                    best = parity;
                }
            }
            if (best < 0) continue;
            std::vector<int32_t> order(n);
            for (size_t k = 0; k < n; ++k) order[k] = hs[(k + size_t(best)) % n];
            split_loop(order);
            any = true;
        }
        return any;
    }

    void split_remaining_loops() {
        for (size_t loop = 0; loop < loop_size_.size(); ++loop)
            if (loop_size_[loop] > 0) split_loop(loop_edges(loop_start_[loop]));
    }

    Mesh& mesh_;
    const FillUpOptions& options_;
    Progress* progress_;
    std::unordered_set<uint64_t> edges_;
    std::vector<int32_t> from_, face_, next_, prev_, loop_;
    std::vector<uint8_t> alive_;
    std::vector<uint32_t> stamp_;
    std::vector<int32_t> on_boundary_;     // open half-edges leaving each vertex
    std::vector<int64_t> loop_size_;
    std::vector<int32_t> loop_start_;      // an alive half-edge of each loop
    std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> queue_;
    std::unique_ptr<NearestNeighbors> samples_;  // only with the data term or bridges
    std::vector<double> spacing_;                // local leaf size per vertex (idem)
    mutable std::vector<uint32_t> knn_idx_;
    mutable std::vector<double> knn_d2_;
    mutable std::vector<int32_t> near_open_, near_faces_;  // scratch of the bridge searches
    std::vector<uint8_t> colour_;           // alternating along each loop: a split needs an even gap
    std::vector<int32_t> loop_piece_, piece_root_;  // with adjacency: each loop's piece, and the pieces' joins
    std::vector<int32_t> out_of_;           // with adjacency: the open half-edge leaving each vertex (-1: none)
    bool even_loops_ = true, bridges_ = false, indexed_faces_ = false;
    mutable CellGrid open_grid_;            // open half-edges' midpoints (bridges)
    FaceGrid faces_;                        // faces by centre (bridges' clearance, intersection tests)
    std::vector<Vec3f> thinned_;            // the samples' strided subset, when there are many
    const std::vector<Vec3f>* sample_points_ = nullptr;  // what samples_ indexes
    int64_t next_bridge_search_ = 0;
    int64_t open_ = 0, initial_open_ = 1;
    FillUpStats stats_;
    double mean_edge_ = 1.0;  // of the quads before the fill-up: the size term's unit
};

}  // namespace

FillUpStats fill_up(Mesh& mesh, const std::vector<BoundaryLoop>& loops, const FillUpOptions& options,
                    Progress* progress) {
    if (!options.bridges || options.max_merges <= 0) {
        Filler filler(mesh, loops, options, progress);
        return filler.run();
    }
    // Handles are expected (max_merges > 0: the data show that many): when the fill-up finds fewer,
    // it runs again from the same start with merges sought more eagerly (at every bridge search,
    // then where a quad would run into another loop, last with the shape filters loosened: a thin
    // handle a few leaves around bends faster than they allow), and the run with the most
    // handles is kept (the first on ties). The cap keeps the looser runs from adding false ones.
    const Mesh start = mesh;
    FillUpStats best_stats;
    Mesh best_mesh;
    for (int variant = 0; variant < 5; ++variant) {
        FillUpOptions o = options;
        o.merge_on_cost = options.merge_on_cost || variant == 1 || variant >= 3;
        if (variant >= 2 && !(o.bridge_meet > 0.0)) o.bridge_meet = 1.0;
        if (variant == 4) {
            o.bridge_min_continuity = -1.0;
            o.min_alignment = 0.3;
            o.bridge_trigger = 0.3;
        }
        Mesh trial = start;
        Filler filler(trial, loops, o, progress);
        const FillUpStats stats = filler.run();
        if (variant == 0 || stats.bridges_merged > best_stats.bridges_merged) {
            best_stats = stats;
            best_mesh = std::move(trial);
        }
        if (best_stats.bridges_merged >= options.max_merges) break;
    }
    mesh = std::move(best_mesh);
    return best_stats;
}

}  // namespace scanquad
