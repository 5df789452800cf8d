#include "interconnect.h"

#include "exceptions.h"
#include "knn.h"
#include "surface_graph.h"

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

// A join that reverses a piece costs this much more (in units of the new edges' length, which
// are far smaller): every join without a reversal comes first.
constexpr double kFlipCost = 1e6;

// The interconnection along the leaf adjacency: each node's tile sets form a forest of disks,
// joined where their samples meet. Every vertex lies on exactly one loop, once.
class ForestConnector {
public:
    ForestConnector(const KdTree& tree, const std::vector<Vec3>& vertices, std::vector<Quad>& quads,
                    const LeafAdjacency& adjacency, bool reverse_pieces, Progress* progress)
        : tree_(tree), v_(vertices), quads_(quads), adj_(adjacency), reverse_pieces_(reverse_pieces), progress_(progress) {
        piece_of_.assign(vertices.size(), -1);
        index_of_.assign(vertices.size(), -1);
        tile_of_node_.assign(tree.nodes.size(), -1);
        for (size_t t = 0; t < tree.tile_nodes.size(); ++t) tile_of_node_[size_t(tree.tile_nodes[t])] = int32_t(t);
        for (const Quad& q : quads) add_face_normal(q);
    }

    //! The forest of the whole tree: its loops.
    std::vector<BoundaryLoop> run() {
        std::vector<int32_t> roots = connect(0);
        // Pieces left apart: joined where their leaves are two steps apart along the surface.
        relaxed_ = true;
        std::vector<uint8_t> side(roots.size(), 2);
        join_all(roots, side);
        std::vector<BoundaryLoop> out;
        out.reserve(roots.size());
        for (int32_t p : roots) out.push_back(std::move(loops_[size_t(p)]));
        return out;
    }

private:
    struct Join {
        double cost = std::numeric_limits<double>::infinity();
        int32_t p = -1, q = -1;  // pieces
        size_t i = 0, j = 0;     // their open half-edges a->b (loop p) and c->d (loop q)
        bool flip = false;       // q is reversed first (its half-edge becomes d->c)
    };

    void add_face_normal(const Quad& q) {
        const Vec3 n = (v_[size_t(q[2])] - v_[size_t(q[0])]).cross(v_[size_t(q[3])] - v_[size_t(q[1])]);
        const double len = n.norm();
        normal_.push_back(len > 0.0 ? Vec3(n / len) : Vec3::Zero());
    }

    int32_t new_piece(BoundaryLoop loop, std::vector<int32_t> faces) {
        const int32_t p = int32_t(loops_.size());
        for (size_t k = 0; k < loop.size(); ++k) {
            piece_of_[size_t(loop[k].from)] = p;
            index_of_[size_t(loop[k].from)] = int32_t(k);
        }
        loops_.push_back(std::move(loop));
        faces_.push_back(std::move(faces));
        return p;
    }

    // Pieces of node `id`'s subtree (indices into loops_).
    std::vector<int32_t> connect(int32_t id) {
        const KdNode& node = tree_.nodes[size_t(id)];
        if (node.tiles == 1) {
            const int32_t t = tile_of_node_[size_t(id)];
            const Quad& q = quads_[size_t(t)];
            return {new_piece({{q[0], t}, {q[1], t}, {q[2], t}, {q[3], t}}, {t})};
        }
        std::vector<int32_t> a = connect(node.child[0]);
        const std::vector<int32_t> b = connect(node.child[1]);
        // Pairs across the split, and any pair with a piece joined here, are tried; pieces of one
        // side were tried below. Best join first, until none is left.
        std::vector<uint8_t> side(a.size(), 0);
        for (int32_t p : b) {
            a.push_back(p);
            side.push_back(1);
        }
        join_all(a, side);
        return a;
    }

    // Joins the pieces `a` (side: 0 and 1 for the two children, 2 for a piece joined here) while
    // any pair may be joined.
    void join_all(std::vector<int32_t>& a, std::vector<uint8_t>& side) {
        for (;;) {
            Join best;
            for (size_t x = 0; x < a.size(); ++x)
                for (size_t y = x + 1; y < a.size(); ++y)
                    if (side[x] != side[y] || side[x] == 2) best_join(a[x], a[y], best);
            if (best.p < 0) break;
            const int32_t merged = join(best);
            size_t keep = 0;
            for (size_t x = 0; x < a.size(); ++x)
                if (a[x] != best.p && a[x] != best.q) {
                    a[keep] = a[x];
                    side[keep++] = side[x];
                }
            a.resize(keep);
            side.resize(keep);
            a.push_back(merged);
            side.push_back(2);
            ++joined_;
            if (progress_) progress_->update(double(joined_) / double(std::max<size_t>(1, tree_.tile_nodes.size() - 1)));
        }
    }

    // Adjacent leaves, or, once relaxed_, leaves with a common neighbour.
    bool near(int32_t u, int32_t v) const {
        if (adj_.adjacent(u, v)) return true;
        if (!relaxed_) return false;
        for (const int32_t* t = adj_.graph.begin(size_t(u)); t != adj_.graph.end(size_t(u)); ++t)
            if (adj_.adjacent(*t, v)) return true;
        return false;
    }

    // The best connector between pieces p and q: open half-edges a->b of the larger and c->d of the
    // smaller with a-d and c-b adjacent leaves, the quad b a d c facing as both faces do; shortest
    // new edges. The tiles' orientation comes from the samples and can be wrong on a part thinner
    // than the sampling resolves: with reverse_pieces, where no such connector exists, the smaller
    // piece reversed (its half-edge d->c, new edges a-c and d-b) is tried, after every join
    // without a reversal.
    void best_join(int32_t p, int32_t q, Join& best) const {
        if (loops_[size_t(p)].size() > loops_[size_t(q)].size()) std::swap(p, q);
        const BoundaryLoop& small = loops_[size_t(p)];
        const BoundaryLoop& large = loops_[size_t(q)];
        for (int flip = 0; flip < (reverse_pieces_ ? 2 : 1); ++flip) {
            for (size_t j = 0; j < small.size(); ++j) {
                int32_t c = small[j].from, d = small[(j + 1) % small.size()].from;
                if (flip) std::swap(c, d);  // reversed, the half-edge runs d -> c: renamed c -> d
                const double face_side = flip ? -1.0 : 1.0;
                for (const int32_t a : candidates(d, q)) {
                    const size_t i = size_t(index_of_[size_t(a)]);
                    const int32_t b = large[(i + 1) % large.size()].from;
                    if (!near(b, c)) continue;
                    const Vec3 &pa = v_[size_t(a)], &pb = v_[size_t(b)], &pc = v_[size_t(c)], &pd = v_[size_t(d)];
                    // The quad b a d c must not twist against the faces it continues.
                    const Vec3 n = (pd - pb).cross(pc - pa);
                    if (!(n.dot(normal_[size_t(large[i].face)]) > 0.0) ||
                        !(face_side * n.dot(normal_[size_t(small[j].face)]) > 0.0))
                        continue;
                    const double cost = (pa - pd).norm() + (pc - pb).norm() + (flip ? kFlipCost : 0.0);
                    const int32_t lo = std::min(p, q), hi = std::max(p, q);
                    if (cost < best.cost || (cost == best.cost && (lo < std::min(best.p, best.q) ||
                                                                   (lo == std::min(best.p, best.q) && hi < std::max(best.p, best.q))))) {
                        best.cost = cost;
                        best.p = q;  // a->b in p's loop of the Join, c->d in q's
                        best.q = p;
                        best.i = i;
                        best.j = j;
                        best.flip = flip;
                    }
                }
            }
            if (best.p >= 0 && !best.flip) return;
        }
    }

    // The vertices of piece q near d (adjacent; once relaxed_, also two steps away), ascending.
    std::vector<int32_t> candidates(int32_t d, int32_t q) const {
        std::vector<int32_t> out;
        for (const int32_t* t = adj_.graph.begin(size_t(d)); t != adj_.graph.end(size_t(d)); ++t) {
            if (piece_of_[size_t(*t)] == q) out.push_back(*t);
            if (!relaxed_) continue;
            for (const int32_t* u = adj_.graph.begin(size_t(*t)); u != adj_.graph.end(size_t(*t)); ++u)
                if (piece_of_[size_t(*u)] == q) out.push_back(*u);
        }
        std::sort(out.begin(), out.end());
        out.erase(std::unique(out.begin(), out.end()), out.end());
        return out;
    }

    // Reverses piece p: its faces (corners 1 and 3 swapped) and its loop.
    void reverse_piece(int32_t p) {
        for (int32_t f : faces_[size_t(p)]) {
            std::swap(quads_[size_t(f)][1], quads_[size_t(f)][3]);
            normal_[size_t(f)] = -normal_[size_t(f)];
        }
        BoundaryLoop& loop = loops_[size_t(p)];
        const size_t n = loop.size();
        BoundaryLoop r(n);
        for (size_t k = 0; k < n; ++k) r[k] = {loop[(n - k) % n].from, loop[(n - k - 1) % n].face};
        loop = std::move(r);
        for (size_t k = 0; k < n; ++k) index_of_[size_t(loop[k].from)] = int32_t(k);
        ++reversed_;
    }

    int32_t join(const Join& join) {
        Join j = join;
        if (j.flip) {  // half-edge j of q ran c -> d; reversed, d -> c sits at nb - 1 - j
            reverse_piece(j.q);
            j.j = loops_[size_t(j.q)].size() - 1 - j.j;
        }
        BoundaryLoop& a = loops_[size_t(j.p)];
        BoundaryLoop& b = loops_[size_t(j.q)];
        const size_t na = a.size(), nb = b.size();
        const int32_t va = a[j.i].from, vb = a[(j.i + 1) % na].from;
        const int32_t vc = b[j.j].from, vd = b[(j.j + 1) % nb].from;
        const int32_t face = int32_t(quads_.size());
        const Quad quad{vb, va, vd, vc};  // b->a and d->c run against the sets' open half-edges
        quads_.push_back(quad);
        add_face_normal(quad);
        BoundaryLoop out;
        out.reserve(na + nb);
        for (size_t k = 1; k < na; ++k) out.push_back(a[(j.i + k) % na]);
        out.push_back({va, face});
        for (size_t k = 1; k < nb; ++k) out.push_back(b[(j.j + k) % nb]);
        out.push_back({vc, face});
        BoundaryLoop().swap(a);
        BoundaryLoop().swap(b);
        std::vector<int32_t> faces = std::move(faces_[size_t(j.p)]);
        faces.insert(faces.end(), faces_[size_t(j.q)].begin(), faces_[size_t(j.q)].end());
        faces.push_back(face);
        std::vector<int32_t>().swap(faces_[size_t(j.q)]);
        return new_piece(std::move(out), std::move(faces));
    }

    const KdTree& tree_;
    const std::vector<Vec3>& v_;
    std::vector<Quad>& quads_;
    const LeafAdjacency& adj_;
    const bool reverse_pieces_;
    Progress* progress_;
    std::vector<BoundaryLoop> loops_;       // by piece; emptied when joined
    std::vector<std::vector<int32_t>> faces_;  // by piece: its quads
    std::vector<int32_t> piece_of_, index_of_;  // each vertex's piece and place on its loop
    std::vector<Vec3> normal_;              // unit normal of each quad
    std::vector<int32_t> tile_of_node_;
    size_t joined_ = 0;
    int64_t reversed_ = 0;
    bool relaxed_ = false;  // at the root, after the joins along adjacent leaves

public:
    int64_t reversed() const { return reversed_; }
};

}  // namespace

InterconnectResult interconnect(const KdTree& tree, const std::vector<Vec3>& vertices, std::vector<Quad> tiles,
                                const InterconnectOptions& options, Progress* progress) {
    InterconnectResult result;
    result.quads = std::move(tiles);
    result.quads.reserve(2 * result.quads.size());
    if (options.adjacency) {
        if (!options.keep_orientation)
            throw InvalidInput("interconnect: the leaf adjacency needs consistently oriented tiles (keep_orientation)");
        ForestConnector forest(tree, vertices, result.quads, *options.adjacency, options.reverse_pieces, progress);
        result.loops = forest.run();
        result.relaxed = forest.reversed();
        double total = 0.0;
        for (size_t t = 0; t < tree.tile_nodes.size(); ++t)
            for (int k = 0; k < 4; ++k)
                total += (vertices[size_t(result.quads[t][size_t(k)])] - vertices[size_t(result.quads[t][size_t((k + 1) % 4)])]).norm();
        result.mean_edge_length = tree.tile_nodes.empty() ? 0.0 : total / double(4 * tree.tile_nodes.size());
        return result;
    }
    Connector connector(tree, vertices, result.quads, options, progress);
    result.loops.push_back(connector.connect(0));
    connector.apply_flips();
    result.mean_edge_length = connector.mean_edge_length();
    result.relaxed = connector.relaxed();
    return result;
}

int64_t drop_lone_tiles(InterconnectResult& joined, int64_t tiles) {
    const auto lone_tile = [&](const BoundaryLoop& loop) {
        const int32_t f = loop.empty() ? -1 : loop[0].face;
        return loop.size() == 4 && f >= 0 && f < tiles &&
               std::all_of(loop.begin(), loop.end(), [&](const BoundaryEdge& e) { return e.face == f; });
    };
    const int64_t count = std::count_if(joined.loops.begin(), joined.loops.end(), lone_tile);
    if (count == 0 || count == int64_t(joined.loops.size())) return 0;  // all lone: nothing else to close over them
    std::vector<uint8_t> lone(joined.quads.size(), 0);
    std::vector<BoundaryLoop> loops;
    for (BoundaryLoop& loop : joined.loops) {
        if (lone_tile(loop))
            lone[size_t(loop[0].face)] = 1;
        else
            loops.push_back(std::move(loop));
    }
    std::vector<int32_t> index(joined.quads.size(), -1);
    std::vector<Quad> quads;
    for (size_t f = 0; f < joined.quads.size(); ++f)
        if (!lone[f]) {
            index[f] = int32_t(quads.size());
            quads.push_back(joined.quads[f]);
        }
    for (BoundaryLoop& loop : loops)
        for (BoundaryEdge& e : loop) e.face = index[size_t(e.face)];
    joined.quads = std::move(quads);
    joined.loops = std::move(loops);
    return count;
}

}  // namespace scanquad
