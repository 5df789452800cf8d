#include "kdtree.h"

#include "exceptions.h"
#include "principal_axes.h"
#include "surface_graph.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <memory>
#include <mutex>
#include <system_error>
#include <thread>

namespace scanquad {

int64_t tiles_for_leaf_size(int64_t points, int64_t leaf_size) {
    int64_t leaves = 8;
    // leaves * leaf_size < points, without the overflow of a huge leaf_size (found by fuzz_pipeline)
    const int64_t needed = points / leaf_size + (points % leaf_size != 0);
    while (leaves < needed && leaves * 2 <= points) leaves *= 2;
    return leaves / 4;
}

int64_t tiles_for_target_faces(int64_t target_faces) {
    // F = 4T - 2: the nearest T, ties towards more faces.
    const int64_t t = (target_faces + 2 + 2) / 4;
    return std::max<int64_t>(2, t);
}

int resolve_threads(int requested) {
    int n = requested;
    if (n <= 0) n = int(std::thread::hardware_concurrency());
    return std::clamp(n, 1, 64);
}

int largest_variance_axis(const std::vector<Vec3f>& points, int64_t begin, int64_t end, int exclude) {
    Vec3 sum = Vec3::Zero(), sq = Vec3::Zero();
    for (int64_t i = begin; i < end; ++i) {
        const Vec3 p = points[size_t(i)].cast<double>();
        sum += p;
        sq += p.cwiseProduct(p);
    }
    const double n = double(end - begin);
    const Vec3 var = (sq - sum.cwiseProduct(sum) / n).cwiseMax(0.0);
    int best = -1;
    for (int a = 0; a < 3; ++a)
        if (a != exclude && (best < 0 || var[a] > var[best])) best = a;
    if (exclude >= 0 && !(var[best] > 0.0)) best = exclude;  // no second axis exists
    return best;
}

namespace {

// Section 3.1's rule along the columns of `frame`, from the node's covariance. In a rotated frame
// an axis without spread still has rounding-level variance: a second axis "exists" when its
// variance is above 1e-10 of the largest.
int frame_axis(const Vec3& var, int exclude) {
    int best = -1;
    for (int a = 0; a < 3; ++a)
        if (a != exclude && (best < 0 || var[a] > var[best])) best = a;
    if (exclude >= 0 && !(var[best] > 1e-10 * var.maxCoeff())) best = exclude;
    return best;
}

int frame_axis(const Eigen::Matrix3d& cov, const Eigen::Matrix3d& frame, int exclude) {
    Vec3 var;
    for (int a = 0; a < 3; ++a) var[a] = std::max(0.0, frame.col(a).dot(cov * frame.col(a)));
    return frame_axis(var, exclude);
}

}  // namespace

int largest_variance_axis(const std::vector<Vec3f>& points, int64_t begin, int64_t end,
                          const Eigen::Matrix3d& frame, int exclude) {
    if (end <= begin) return exclude >= 0 ? exclude : 0;
    return frame_axis(covariance_of(points.data() + begin, end - begin), frame, exclude);
}

bool is_alignment_node(const KdTree& tree, int32_t id) {
    const KdNode& n = tree.nodes[size_t(id)];
    if (n.frame < 0) return false;
    return n.parent < 0 || tree.nodes[size_t(n.parent)].frame != n.frame;
}

Eigen::Matrix3d frame_of(const KdTree& tree, int32_t id) {
    const int32_t f = tree.nodes[size_t(id)].frame;
    return f < 0 ? Eigen::Matrix3d::Identity() : tree.frames[size_t(f)];
}

Vec3 split_direction(const KdTree& tree, int32_t id) {
    const int axis = tree.nodes[size_t(id)].axis;
    return axis < 0 || axis == kPieceSplit ? Vec3::Zero() : Vec3(frame_of(tree, id).col(axis));
}

namespace {

// Re-estimation stops at this depth whatever align_depth says (frame slots: 2^(depth+1) - 1).
constexpr int kMaxAlignDepth = 16;
// Below this many samples a node keeps its parent's axes (too few for a robust estimate).
constexpr int64_t kMinAlignSamples = 16;

// Pieces this share of a node's tiles' worth of samples or larger get tiles of their own; smaller
// ones (crumbs of a surface that mostly lies outside the cell) stay with the largest piece.
constexpr double kPieceTiles = 0.25;

// Thrown in a thread when another thread failed; the failure itself is in Shared::error.
struct Stopped {};

// What the threads share: the progress count, the stop flag and the first failure.
struct Shared {
    std::atomic<int64_t> done{0};
    std::atomic<bool> stop{false};
    std::mutex mutex;
    std::condition_variable wake;
    std::exception_ptr error;

    void fail(std::exception_ptr e) {
        {
            std::lock_guard<std::mutex> lock(mutex);
            if (!error) error = std::move(e);
        }
        stop = true;
        wake.notify_all();
    }
};

// One subtree to build: its root `id` (already filled in by its parent), where its descendants
// go, its first tile's slot, its frame slot (heap numbering: root 1, children 2s and 2s + 1)
// and its depth.
struct Task {
    int32_t id;
    int32_t first_child;
    int64_t tile;
    int64_t slot;
    int depth;
};

struct Builder {
    std::vector<Vec3f>& points;
    KdTree& tree;
    const KdTreeOptions& options;
    Progress* progress;
    Shared& shared;
    const SampledNormals* normals = nullptr;  //!< adaptive with feature axes: the cloud's normals
    int align_depth = 0;                   //!< effective re-estimation depth (adaptive)
    std::vector<Eigen::Matrix3d> slots;    //!< frame slots, by heap number - 1 (adaptive)
    std::vector<int32_t> position;         //!< with a graph: where each graph point is now (tree.order's inverse)

    void report() {
        if (progress) progress->update(double(shared.done.load()) / double(points.size()));
    }

    void fill(int32_t id, int64_t begin, int64_t end, int32_t parent, int32_t tiles) {
        KdNode& node = tree.nodes[size_t(id)];
        node.begin = begin;
        node.end = end;
        node.parent = parent;
        node.tiles = tiles;
        node.frame = tree.nodes[size_t(parent)].frame;  // inherited unless it re-estimates
    }

    // Variances of the projections onto the columns of R over points[b, e): float dot products,
    // float64 sums about the first sample.
    Vec3 frame_variances(int64_t b, int64_t e, const Eigen::Matrix3d& R) const {
        const Eigen::Matrix3f Rt = R.transpose().cast<float>();
        const Vec3f shift = points[size_t(b)];
        Vec3 sum = Vec3::Zero(), sq = Vec3::Zero();
        for (int64_t i = b; i < e; ++i) {
            const Vec3 q = (Rt * (points[size_t(i)] - shift)).cast<double>();
            sum += q;
            sq += q.cwiseProduct(q);
        }
        const double n = double(e - b);
        return (sq - sum.cwiseProduct(sum) / n).cwiseMax(0.0);
    }

    // Reorders points[b, e) (and, with a graph, tree.order alike) so that the first m - b are those
    // of smallest key, as std::nth_element does.
    template <typename Key>
    void select(int64_t b, int64_t m, int64_t e, const Key& key) {
        if (!options.graph) {
            std::nth_element(points.begin() + b, points.begin() + m, points.begin() + e,
                             [&key](const Vec3f& p, const Vec3f& q) { return key(p) < key(q); });
            return;
        }
        const size_t n = size_t(e - b);
        std::vector<float> k(n);
        std::vector<int32_t> perm(n);
        for (size_t i = 0; i < n; ++i) {
            k[i] = key(points[size_t(b) + i]);
            perm[i] = int32_t(i);
        }
        std::nth_element(perm.begin(), perm.begin() + (m - b), perm.end(), [&k](int32_t x, int32_t y) {
            return k[size_t(x)] != k[size_t(y)] ? k[size_t(x)] < k[size_t(y)] : x < y;
        });
        apply(b, perm);
    }

    // points[b + i] and tree.order[b + i] become those at b + perm[i]; `position` follows.
    void apply(int64_t b, const std::vector<int32_t>& perm) {
        const size_t n = perm.size();
        std::vector<Vec3f> p(n);
        std::vector<int32_t> o(n);
        for (size_t i = 0; i < n; ++i) {
            p[i] = points[size_t(b + perm[i])];
            o[i] = tree.order[size_t(b + perm[i])];
        }
        for (size_t i = 0; i < n; ++i) {
            points[size_t(b) + i] = p[i];
            tree.order[size_t(b) + i] = o[i];
            position[size_t(o[i])] = int32_t(b + int64_t(i));
        }
    }

    // The pieces of points[b, e): each point's label (0.., by first point) in `label`, through the
    // graph's links that stay inside the range; returns their sizes.
    std::vector<int64_t> pieces(int64_t b, int64_t e, std::vector<int32_t>& label) const {
        const size_t n = size_t(e - b);
        label.assign(n, -1);
        std::vector<int64_t> sizes;
        std::vector<int32_t> stack;
        for (size_t s = 0; s < n; ++s) {
            if (label[s] >= 0) continue;
            const int32_t c = int32_t(sizes.size());
            sizes.push_back(0);
            label[s] = c;
            stack.assign(1, int32_t(s));
            while (!stack.empty()) {
                const size_t i = size_t(stack.back());
                stack.pop_back();
                ++sizes[size_t(c)];
                const size_t id = size_t(tree.order[size_t(b) + i]);
                for (const int32_t* t = options.graph->begin(id); t != options.graph->end(id); ++t) {
                    const int64_t q = position[size_t(*t)];
                    if (q < b || q >= e || label[size_t(q - b)] >= 0) continue;
                    label[size_t(q - b)] = c;
                    stack.push_back(int32_t(q - b));
                }
            }
        }
        return sizes;
    }

    // With a graph: when points[b, e) hold two or more pieces of at least `least` samples, moves
    // the largest (with the pieces smaller than `least`) to the front and returns its size;
    // otherwise 0 (one piece: split by a plane).
    int64_t largest_piece_first(int64_t b, int64_t e, double least) {
        if (!options.graph) return 0;
        std::vector<int32_t> label;
        const std::vector<int64_t> sizes = pieces(b, e, label);
        if (sizes.size() < 2) return 0;
        size_t largest = 0, significant = 0;
        for (size_t c = 0; c < sizes.size(); ++c) {
            if (sizes[c] > sizes[largest]) largest = c;
            significant += double(sizes[c]) >= least;
        }
        if (significant < 2) return 0;
        std::vector<uint8_t> front(sizes.size());
        int64_t count = 0;
        for (size_t c = 0; c < sizes.size(); ++c) {
            front[c] = c == largest || double(sizes[c]) < least;
            if (front[c]) count += sizes[c];
        }
        std::vector<int32_t> perm;
        perm.reserve(label.size());
        for (int pass = 1; pass >= 0; --pass)
            for (size_t i = 0; i < label.size(); ++i)
                if (front[size_t(label[i])] == pass) perm.push_back(int32_t(i));
        apply(b, perm);
        return count;
    }

    // The largest piece of points[b, e) first; returns its size (e - b without a graph).
    int64_t largest_first(int64_t b, int64_t e) {
        if (!options.graph) return e - b;
        std::vector<int32_t> label;
        const std::vector<int64_t> sizes = pieces(b, e, label);
        if (sizes.size() < 2) return e - b;
        const size_t largest = size_t(std::max_element(sizes.begin(), sizes.end()) - sizes.begin());
        std::vector<int32_t> perm;
        perm.reserve(label.size());
        for (int pass = 1; pass >= 0; --pass)
            for (size_t i = 0; i < label.size(); ++i)
                if ((size_t(label[i]) == largest) == bool(pass)) perm.push_back(int32_t(i));
        apply(b, perm);
        return sizes[largest];
    }

    // Splits `id` by piece: children c0 and c0 + 1 hold the first `left_count` samples and the rest.
    void split_at(int32_t id, int64_t left_count, int axis, int32_t c0, int32_t left_tiles, int32_t right_tiles) {
        const int64_t b = tree.nodes[size_t(id)].begin, e = tree.nodes[size_t(id)].end;
        fill(c0, b, b + left_count, id, left_tiles);
        fill(c0 + 1, b + left_count, e, id, right_tiles);
        KdNode& node = tree.nodes[size_t(id)];
        node.axis = int8_t(axis);
        node.child[0] = c0;
        node.child[1] = c0 + 1;
    }

    // Splits `id` into children c0 and c0 + 1 holding `left_count` and the rest of its samples.
    // `cov`: the node's covariance when already known (adaptive mode only).
    // With `used` >= 0, only the first `used` samples take part (the rest stay last, in child 1).
    void split(int32_t id, int64_t left_count, int exclude_axis, int32_t c0, int32_t left_tiles, int32_t right_tiles,
               const Eigen::Matrix3d* cov = nullptr, int64_t used = -1) {
        const int64_t b = tree.nodes[size_t(id)].begin;
        const int64_t e = used >= 0 ? b + used : tree.nodes[size_t(id)].end;
        const int64_t m = b + left_count;
        const int32_t frame = tree.nodes[size_t(id)].frame;
        int axis;
        if (frame < 0) {
            axis = largest_variance_axis(points, b, e, exclude_axis);
            select(b, m, e, [axis](const Vec3f& p) { return p[axis]; });
        } else {
            const Eigen::Matrix3d& R = slots[size_t(frame)];
            axis = cov ? frame_axis(*cov, R, exclude_axis) : frame_axis(frame_variances(b, e, R), exclude_axis);
            const Vec3f u = R.col(axis).cast<float>();
            const float ux = u.x(), uy = u.y(), uz = u.z();
            select(b, m, e, [ux, uy, uz](const Vec3f& p) { return p.x() * ux + p.y() * uy + p.z() * uz; });
        }
        split_at(id, left_count, axis, c0, left_tiles, right_tiles);
    }

    // Adaptive mode: the root always, and nodes down to align_depth when their inherited axes
    // do not fit their samples, take their own robust principal axes. Returns the node's
    // least-squares covariance when it was computed on the way (saves a pass), else nullptr.
    const Eigen::Matrix3d* choose_frame(const Task& t, Eigen::Matrix3d& cov) {
        if (!options.adaptive) return nullptr;
        KdNode& node = tree.nodes[size_t(t.id)];
        const int64_t n = node.end - node.begin;
        if (t.depth == 0) {
            const PrincipalAxes pa = robust_principal_axes(points.data() + node.begin, n);
            slots[0] = pa.ok ? pa.axes : Eigen::Matrix3d::Identity();
            node.frame = 0;
            if (!pa.ok || n > RobustAxesOptions{}.max_samples) return nullptr;  // subsampled: not the node's
            cov = pa.plain_covariance;
            return &cov;
        }
        if (t.depth > align_depth || node.tiles < 1 || n < kMinAlignSamples) return nullptr;
        const PrincipalAxes pa = robust_principal_axes(points.data() + node.begin, n);
        if (!pa.ok) return nullptr;
        const Eigen::Matrix3d& inherited = slots[size_t(node.frame)];
        const Eigen::Matrix3d own =
            normals ? follow_feature_axes(pa, normals->tensor(points.data() + node.begin, n), inherited,
                                          options.distinct_ratio, options.feature_ratio)
                    : follow_principal_axes(pa, inherited, options.distinct_ratio);
        if (frame_angle(own, inherited) > options.realign_degrees * (M_PI / 180.0)) {
            const int32_t slot = int32_t(t.slot - 1);
            slots[size_t(slot)] = own;
            node.frame = slot;
        }
        if (n > RobustAxesOptions{}.max_samples) return nullptr;  // subsampled: not the node's covariance
        cov = pa.plain_covariance;
        return &cov;
    }

    void run(const Task& t, int budget, bool caller) {
        if (shared.stop.load(std::memory_order_relaxed)) throw Stopped{};
        Eigen::Matrix3d cov;
        const Eigen::Matrix3d* known = choose_frame(t, cov);
        const KdNode node = tree.nodes[size_t(t.id)];
        const int64_t n = node.end - node.begin;
        if (node.tiles > 1) {
            int32_t left = node.tiles / 2, right = node.tiles - left;
            const int64_t piece = largest_piece_first(node.begin, node.end, kPieceTiles * double(n) / node.tiles);
            // By piece: tiles in proportion to the samples, at least one (and 4 samples per tile) each.
            const int64_t lo = std::max<int64_t>(1, node.tiles - (n - piece) / 4);
            const int64_t hi = std::min<int64_t>(node.tiles - 1, piece / 4);
            const int64_t share = piece > 0 && lo <= hi
                ? std::min(hi, std::max(lo, int64_t(std::llround(double(node.tiles) * double(piece) / double(n)))))
                : 0;
            if (share >= 1 && share <= node.tiles - 1 && 4 * share <= piece && 4 * (node.tiles - share) <= n - piece) {
                left = int32_t(share);
                right = node.tiles - left;
                split_at(t.id, piece, kPieceSplit, t.first_child, left, right);
            } else {
                // Quantile split: each child keeps its share of the samples (at least 4 per tile).
                split(t.id, n * left / node.tiles, -1, t.first_child, left, right, known);
            }
            // Child 0's descendants follow both children; child 1's follow child 0's 8 left - 2.
            const Task a{t.first_child, t.first_child + 2, t.tile, 2 * t.slot, t.depth + 1};
            const Task b{t.first_child + 1, t.first_child + 2 + (8 * left - 2), t.tile + left, 2 * t.slot + 1,
                         t.depth + 1};
            if (budget > 1) {
                fork(a, budget / 2, b, budget - budget / 2, caller);
            } else {
                run(a, 1, caller);
                run(b, 1, caller);
            }
            return;
        }
        // A tile node: its two children (level n-1) each split once more into two leaves, never
        // along the tile node's own axis when a second axis exists (section 3.4), in its frame.
        // With a graph the tile lies on the node's largest piece: the other pieces' samples (crumbs
        // of surfaces that mostly lie outside the cell) go last, into the last leaf, and are left
        // out of its fit and adjacency (tree.leaf_samples).
        tree.tile_nodes[size_t(t.tile)] = t.id;
        const int64_t largest = largest_first(node.begin, node.end);
        const int64_t used = largest >= 4 ? largest : n;
        split(t.id, used / 2, -1, t.first_child, 0, 0, used == n ? known : nullptr, used);
        const int tile_axis = tree.nodes[size_t(t.id)].axis;
        for (int c = 0; c < 2; ++c) {
            const int32_t pair = t.first_child + c;
            const int64_t pair_used = c == 0 ? used / 2 : used - used / 2;
            const int32_t leaf0 = t.first_child + 2 + 2 * c;
            split(pair, pair_used / 2, tile_axis, leaf0, 0, 0, nullptr, pair_used);
            for (int l = 0; l < 2; ++l) {
                const size_t slot = size_t(4 * t.tile + 2 * c + l);
                tree.leaves[slot] = leaf0 + l;
                if (!options.graph) continue;
                const KdNode& leaf = tree.nodes[size_t(leaf0 + l)];
                const int64_t own = c == 1 && l == 1 ? pair_used - pair_used / 2 : leaf.end - leaf.begin;
                tree.leaf_samples[slot] = largest_first(leaf.begin, leaf.begin + own);
            }
        }
        shared.done.fetch_add(n, std::memory_order_relaxed);
        if (caller) report();
    }

    // Builds `a` on a new thread and `b` on this one. Only the caller's thread reports progress;
    // it keeps reporting while it waits. Any failure stops both and is rethrown by build_kdtree.
    void fork(const Task& a, int budget_a, const Task& b, int budget_b, bool caller) {
        bool finished = false;
        std::thread worker;
        try {
            worker = std::thread([this, a, budget_a, &finished] {
                try {
                    run(a, budget_a, false);
                } catch (const Stopped&) {
                } catch (...) {
                    shared.fail(std::current_exception());
                }
                {
                    std::lock_guard<std::mutex> lock(shared.mutex);
                    finished = true;
                }
                shared.wake.notify_all();
            });
        } catch (const std::system_error&) {  // no thread available: build both here
            run(a, budget_a, caller);
            run(b, budget_b, caller);
            return;
        }
        try {
            run(b, budget_b, caller);
            std::unique_lock<std::mutex> lock(shared.mutex);
            while (!finished) {
                shared.wake.wait_for(lock, std::chrono::milliseconds(20));
                if (caller && !finished) {
                    lock.unlock();
                    report();
                    lock.lock();
                }
            }
        } catch (...) {
            shared.stop = true;
            worker.join();
            throw;
        }
        worker.join();
        if (shared.stop) throw Stopped{};
    }
};

// Renumbers the used frame slots in order of first use by node index.
void compact_frames(KdTree& tree, const std::vector<Eigen::Matrix3d>& slots) {
    std::vector<int32_t> index(slots.size(), -1);
    for (KdNode& node : tree.nodes) {
        if (node.frame < 0) continue;
        int32_t& f = index[size_t(node.frame)];
        if (f < 0) {
            f = int32_t(tree.frames.size());
            tree.frames.push_back(slots[size_t(node.frame)]);
        }
        node.frame = f;
    }
}

int tree_depth_above_tiles(int64_t tiles) {
    int d = 0;
    while ((int64_t(1) << d) < tiles) ++d;
    return d;
}

}  // namespace

KdTree build_kdtree(std::vector<Vec3f>& points, int64_t tiles, const KdTreeOptions& options, Progress* progress) {
    if (tiles < 2 || 4 * tiles > int64_t(points.size()))
        throw InvalidInput("build_kdtree: need 2 <= tiles <= points/4");
    if (8 * tiles - 1 > int64_t(INT32_MAX))
        throw InvalidInput("build_kdtree: too many tiles for 32-bit node indices; use a larger leaf_size");
    if (options.align_depth < 0) throw InvalidInput("align_depth must be 0 or more");
    KdTree tree;
    tree.nodes.resize(size_t(8 * tiles - 1));
    tree.tile_nodes.resize(size_t(tiles));
    tree.leaves.resize(size_t(4 * tiles));
    Shared shared;
    std::unique_ptr<SampledNormals> normals;
    if (options.adaptive && options.feature_ratio > 0.0) normals = std::make_unique<SampledNormals>(points);
    Builder builder{points, tree, options, progress, shared, normals.get(), 0, {}, {}};
    if (options.adaptive) {
        builder.align_depth = std::min({options.align_depth, kMaxAlignDepth, tree_depth_above_tiles(tiles)});
        builder.slots.assign((size_t(1) << (builder.align_depth + 1)) - 1, Eigen::Matrix3d::Identity());
    }
    if (options.graph) {
        if (options.graph->size() != points.size())
            throw InvalidInput("build_kdtree: the sample graph must have one node per point");
        tree.order.resize(points.size());
        builder.position.resize(points.size());
        for (size_t i = 0; i < points.size(); ++i) tree.order[i] = builder.position[i] = int32_t(i);
        tree.leaf_samples.resize(tree.leaves.size());
    }
    KdNode& root = tree.nodes[0];
    root.begin = 0;
    root.end = int64_t(points.size());
    root.tiles = int32_t(tiles);
    try {
        builder.run(Task{0, 1, 0, 1, 0}, resolve_threads(options.threads), true);
    } catch (const Stopped&) {
    }
    if (shared.error) std::rethrow_exception(shared.error);
    if (options.adaptive) compact_frames(tree, builder.slots);
    return tree;
}

KdTree build_kdtree(std::vector<Vec3f>& points, int64_t tiles, Progress* progress) {
    return build_kdtree(points, tiles, KdTreeOptions{}, progress);
}

}  // namespace scanquad
