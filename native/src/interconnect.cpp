#include "interconnect.h"

#include "knn.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <limits>

namespace scanquad {

Vec3 edge_normal(const Vec3& a, const Vec3& b, const Vec3& centroid, const Vec3& face_normal) {
    const Vec3 dir = b - a;
    const Vec3 away = 0.5 * (a + b) - centroid;
    Vec3 n = dir.cross(face_normal);
    if (!(n.squaredNorm() > 0.0)) {  // degenerate quad: fall back to the direction away from it
        const double len2 = dir.squaredNorm();
        n = len2 > 0.0 ? Vec3(away - dir * (away.dot(dir) / len2)) : away;
    }
    if (n.dot(away) < 0.0) n = -n;
    const double len = n.norm();
    return len > 0.0 ? Vec3(n / len) : Vec3::Zero();
}

namespace {

struct EdgeGeometry {
    Vec3 mid, normal;
};

struct Candidate {
    double sq_dist;
    int32_t i, j;
    int facing;  // how many of the two edge normals point at the other edge
};

class Connector {
public:
    Connector(const KdTree& tree, const std::vector<Vec3>& vertices, std::vector<Quad>& quads,
              const InterconnectOptions& options, Progress* progress)
        : tree_(tree), v_(vertices), quads_(quads), options_(options), progress_(progress) {
        owner_.assign(quads.size(), -1);
        for (size_t t = 0; t < tree.tile_nodes.size(); ++t) owner_[t] = tree.tile_nodes[t];
        for (const Quad& q : quads) add_face_geometry(q);
        double total = 0.0;
        for (const Quad& q : quads)
            for (int k = 0; k < 4; ++k) total += (v_[size_t(q[size_t(k)])] - v_[size_t(q[size_t((k + 1) % 4)])]).norm();
        mean_edge_ = quads.empty() ? 0.0 : total / double(4 * quads.size());
        flip_.assign(tree.nodes.size(), 0);
        tile_of_node_.assign(tree.nodes.size(), -1);
        for (size_t t = 0; t < tree.tile_nodes.size(); ++t) tile_of_node_[size_t(tree.tile_nodes[t])] = int32_t(t);
    }

    BoundaryLoop connect(int32_t id) {
        const KdNode& node = tree_.nodes[size_t(id)];
        if (node.tiles == 1) {
            const int32_t t = tile_of_node_[size_t(id)];
            const Quad& q = quads_[size_t(t)];
            return {{q[0], t}, {q[1], t}, {q[2], t}, {q[3], t}};
        }
        BoundaryLoop a = connect(node.child[0]);
        BoundaryLoop b = connect(node.child[1]);
        BoundaryLoop joined = join(id, a, b);
        ++joined_;
        if (progress_) progress_->update(double(joined_) / double(std::max<size_t>(1, tree_.tile_nodes.size() - 1)));
        return joined;
    }

    // Applies the flips collected on the way up: a face is reversed when an odd number of the
    // nodes from its owner up to the root were flipped.
    void apply_flips() {
        std::vector<uint8_t> absolute(tree_.nodes.size(), 0);
        for (size_t id = 0; id < tree_.nodes.size(); ++id) {  // parents precede children
            const int32_t parent = tree_.nodes[id].parent;
            absolute[id] = uint8_t(flip_[id] ^ (parent >= 0 ? absolute[size_t(parent)] : 0));
        }
        for (size_t f = 0; f < quads_.size(); ++f)
            if (absolute[size_t(owner_[f])]) std::swap(quads_[f][1], quads_[f][3]);
    }

    double mean_edge_length() const { return mean_edge_; }
    int64_t relaxed() const { return relaxed_; }

private:
    void add_face_geometry(const Quad& q) {
        const Vec3 &a = v_[size_t(q[0])], &b = v_[size_t(q[1])], &c = v_[size_t(q[2])], &d = v_[size_t(q[3])];
        centroid_.push_back(0.25 * (a + b + c + d));
        normal_.push_back((c - a).cross(d - b));
    }

    EdgeGeometry geometry(const BoundaryLoop& loop, size_t i) const {
        const Vec3& a = v_[size_t(loop[i].from)];
        const Vec3& b = v_[size_t(loop[(i + 1) % loop.size()].from)];
        const size_t f = size_t(loop[i].face);
        return {0.5 * (a + b), edge_normal(a, b, centroid_[f], normal_[f])};
    }

    static BoundaryLoop reversed(const BoundaryLoop& loop) {
        const size_t n = loop.size();
        BoundaryLoop r(n);
        for (size_t k = 0; k < n; ++k) r[k] = {loop[(n - k) % n].from, loop[(n - k - 1) % n].face};
        return r;
    }

    // Candidate pairs (i in a, j in b): for each edge of a, the nearest edges of b by midpoint.
    // With `reach` finite, only edges whose midpoint lies within `reach` of the other set's
    // bounding box take part: every pair closer than `reach` is still found, with the same
    // neighbour ranks, since all midpoints of a set lie in the bounding box of its vertices.
    std::vector<Candidate> candidates(const BoundaryLoop& a, const BoundaryLoop& b, double reach) const {
        const Eigen::AlignedBox3d box_a = bounds(a), box_b = bounds(b);
        std::vector<EdgeGeometry> ga, gb;
        std::vector<int32_t> ia, ib;
        std::vector<Vec3> mids;
        for (size_t i = 0; i < a.size(); ++i) {
            const EdgeGeometry g = geometry(a, i);
            if (box_b.exteriorDistance(g.mid) <= reach) {
                ga.push_back(g);
                ia.push_back(int32_t(i));
            }
        }
        for (size_t j = 0; j < b.size(); ++j) {
            const EdgeGeometry g = geometry(b, j);
            if (box_a.exteriorDistance(g.mid) <= reach) {
                gb.push_back(g);
                ib.push_back(int32_t(j));
                mids.push_back(g.mid);
            }
        }
        std::vector<Candidate> out;
        if (ga.empty() || gb.empty()) return out;
        const NearestNeighbors index(mids);
        std::vector<uint32_t> idx;
        std::vector<double> d2;
        for (size_t i = 0; i < ga.size(); ++i) {
            index.knn(ga[i].mid, options_.neighbors, idx, d2);
            for (size_t k = 0; k < idx.size(); ++k) {
                const size_t j = idx[k];
                const Vec3 ab = gb[j].mid - ga[i].mid;
                const int facing = int(ga[i].normal.dot(ab) > 0.0) + int(gb[j].normal.dot(-ab) > 0.0);
                out.push_back({d2[k], ia[i], ib[j], facing});
            }
        }
        // nanoflann does not order equal distances: sort for a deterministic choice.
        std::sort(out.begin(), out.end(), [](const Candidate& x, const Candidate& y) {
            if (x.sq_dist != y.sq_dist) return x.sq_dist < y.sq_dist;
            if (x.i != y.i) return x.i < y.i;
            return x.j < y.j;
        });
        return out;
    }

    Eigen::AlignedBox3d bounds(const BoundaryLoop& loop) const {
        Eigen::AlignedBox3d box;  // every vertex of a set lies on its loop
        for (const BoundaryEdge& e : loop) box.extend(v_[size_t(e.from)]);
        return box;
    }

    BoundaryLoop join(int32_t id, BoundaryLoop& a, BoundaryLoop& b) {
        const double thr = options_.lambda * mean_edge_;
        std::vector<Candidate> all = candidates(a, b, 4.0 * thr);
        // Filter levels, strictest first (SPEC: relax in steps, never fail).
        struct Level { int facing; double max_dist; };
        const Level levels[] = {{2, thr}, {2, 4.0 * thr}, {1, 4.0 * thr},
                                {0, std::numeric_limits<double>::infinity()}};
        int32_t best_i = -1, best_j = -1;
        bool best_flip = false;
        for (size_t level = 0; level < 4 && best_i < 0; ++level) {
            if (level == 3) all = candidates(a, b, std::numeric_limits<double>::infinity());
            double best_cost = std::numeric_limits<double>::infinity();
            int considered = 0;
            for (const Candidate& c : all) {
                if (c.facing < levels[level].facing || c.sq_dist > levels[level].max_dist * levels[level].max_dist) continue;
                if (considered++ >= options_.max_pairs) break;
                const Vec3& pa = v_[size_t(a[size_t(c.i)].from)];
                const Vec3& pb = v_[size_t(a[(size_t(c.i) + 1) % a.size()].from)];
                const Vec3& pc = v_[size_t(b[size_t(c.j)].from)];
                const Vec3& pd = v_[size_t(b[(size_t(c.j) + 1) % b.size()].from)];
                // Keep b's orientation: new edges a-d and c-b; flip b: new edges a-c and d-b.
                const double keep = (pa - pd).norm() + (pc - pb).norm();
                const double flip = (pa - pc).norm() + (pd - pb).norm();
                const bool do_flip = !options_.keep_orientation && flip < keep;
                const double cost = do_flip ? flip : keep;
                if (cost < best_cost) {
                    best_cost = cost;
                    best_i = c.i;
                    best_j = c.j;
                    best_flip = do_flip;
                }
            }
            if (best_i >= 0 && level > 0) ++relaxed_;
        }
        const int32_t child_b = tree_.nodes[size_t(id)].child[1];
        size_t j = size_t(best_j);
        if (best_flip) {
            b = reversed(b);
            j = b.size() - 1 - j;
            flip_[size_t(child_b)] ^= 1;
        }
        const size_t i = size_t(best_i), na = a.size(), nb = b.size();
        const int32_t va = a[i].from, vb = a[(i + 1) % na].from;
        const int32_t vc = b[j].from, vd = b[(j + 1) % nb].from;
        const int32_t face = int32_t(quads_.size());
        const Quad q{vb, va, vd, vc};  // b->a and d->c run against the sets' open half-edges
        quads_.push_back(q);
        owner_.push_back(id);
        add_face_geometry(q);

        BoundaryLoop out;
        out.reserve(na + nb);
        for (size_t k = 1; k < na; ++k) out.push_back(a[(i + k) % na]);
        out.push_back({va, face});
        for (size_t k = 1; k < nb; ++k) out.push_back(b[(j + k) % nb]);
        out.push_back({vc, face});
        return out;
    }

    const KdTree& tree_;
    const std::vector<Vec3>& v_;
    std::vector<Quad>& quads_;
    const InterconnectOptions& options_;
    Progress* progress_;
    std::vector<int32_t> owner_;       // node owning each quad
    std::vector<Vec3> centroid_, normal_;
    std::vector<uint8_t> flip_;        // per node: its subtree's faces are reversed
    std::vector<int32_t> tile_of_node_;
    double mean_edge_ = 0.0;
    int64_t relaxed_ = 0;
    size_t joined_ = 0;
};

}  // namespace

InterconnectResult interconnect(const KdTree& tree, const std::vector<Vec3>& vertices, std::vector<Quad> tiles,
                                const InterconnectOptions& options, Progress* progress) {
    InterconnectResult result;
    result.quads = std::move(tiles);
    result.quads.reserve(2 * result.quads.size());
    Connector connector(tree, vertices, result.quads, options, progress);
    result.loop = connector.connect(0);
    connector.apply_flips();
    result.mean_edge_length = connector.mean_edge_length();
    result.relaxed = connector.relaxed();
    return result;
}

}  // namespace scanquad
