#include "surface_graph.h"

#include "knn.h"
#include "parallel.h"
#include "union_find.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <atomic>
#include <cmath>

namespace scanquad {

namespace {

// Compressed rows from (i, j) pairs, both directions given: sorted, duplicates removed.
SampleGraph from_pairs(size_t n, std::vector<std::pair<int32_t, int32_t>>& pairs) {
    std::sort(pairs.begin(), pairs.end());
    pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
    SampleGraph g;
    g.offsets.assign(n + 1, 0);
    for (const auto& [i, j] : pairs) ++g.offsets[size_t(i) + 1];
    for (size_t i = 0; i < n; ++i) g.offsets[i + 1] += g.offsets[i];
    g.targets.resize(pairs.size());
    for (size_t e = 0; e < pairs.size(); ++e) g.targets[e] = pairs[e].second;
    return g;
}

// A graph piece of at most this many samples is searched whole for its nearest outsider (so a
// cluster of duplicated points finds one); larger ones through their kLinkSearch nearest each,
// or exactly once at most kExactPieces pieces are left.
constexpr size_t kWholeSearch = 256;
constexpr int kLinkSearch = 32;
constexpr int kLinkRounds = 32;
constexpr size_t kExactPieces = 16;  // at most this many pieces: each searched exactly

// Links the pieces of the graph (edges in `pairs`, both directions) that the k nearest leave
// apart: each piece but the largest to its nearest sample outside it, round after round until one
// piece is left or no piece finds an outsider. The surface a piece of the cloud samples is one:
// a cluster of repeated points, or a part thinner than k samples across, must not become a
// separate closed mesh.
void link_pieces(const std::vector<Vec3f>& points, const NearestNeighbors& index, int k,
                 std::vector<std::pair<int32_t, int32_t>>& pairs) {
    const size_t n = points.size();
    for (int round = 0; round < kLinkRounds; ++round) {
        UnionFind<int32_t> uf(n);
        for (const auto& [i, j] : pairs) uf.unite(i, j);
        std::vector<int32_t> root(n);
        std::vector<size_t> size(n, 0);
        for (size_t i = 0; i < n; ++i) ++size[size_t(root[i] = uf.find(int32_t(i)))];
        int32_t largest = 0;
        size_t pieces = 0;
        for (size_t i = 0; i < n; ++i)
            if (size[i] > 0) {
                ++pieces;
                if (size[i] > size[size_t(largest)]) largest = int32_t(i);
            }
        if (pieces <= 1) return;
        std::vector<std::vector<int32_t>> members(n);
        for (size_t i = 0; i < n; ++i)
            if (root[i] != largest) members[size_t(root[i])].push_back(int32_t(i));
        bool linked = false;
        std::vector<uint32_t> idx;
        std::vector<double> d2;
        for (size_t r = 0; r < n; ++r) {
            const std::vector<int32_t>& piece = members[r];
            if (piece.empty()) continue;
            double best = HUGE_VAL;
            int32_t from = -1, to = -1;
            if (pieces <= kExactPieces && piece.size() > kWholeSearch) {
                // Few pieces left: the nearest outsider exactly, over an index of the others.
                std::vector<Vec3f> others;
                std::vector<int32_t> id;
                for (size_t i = 0; i < n; ++i)
                    if (root[i] != int32_t(r)) {
                        others.push_back(points[i]);
                        id.push_back(int32_t(i));
                    }
                const NearestNeighbors outside(others);
                for (int32_t p : piece) {
                    outside.knn(points[size_t(p)].cast<double>(), 1, idx, d2);
                    if (!idx.empty() && d2[0] < best) {
                        best = d2[0];
                        from = p;
                        to = id[idx[0]];
                    }
                }
            } else {
                const int search = piece.size() <= kWholeSearch ? int(std::min(n, piece.size() + size_t(k))) : kLinkSearch;
                for (int32_t p : piece) {
                    index.knn(points[size_t(p)].cast<double>(), search, idx, d2);
                    for (size_t m = 0; m < idx.size(); ++m)
                        if (root[idx[m]] != int32_t(r)) {
                            if (d2[m] < best) {
                                best = d2[m];
                                from = p;
                                to = int32_t(idx[m]);
                            }
                            break;  // the nearest outsider of p
                        }
                }
            }
            if (from < 0) continue;
            pairs.emplace_back(from, to);
            pairs.emplace_back(to, from);
            linked = true;
        }
        if (!linked) return;
    }
}

}  // namespace

SampleGraph sample_graph(const std::vector<Vec3f>& points, const SampleGraphOptions& options) {
    const size_t n = points.size();
    const int k = std::max(1, std::min<int>(options.neighbors, int(n) - 1));
    if (n < 2) {
        SampleGraph g;
        g.offsets.assign(n + 1, 0);
        return g;
    }
    const NearestNeighbors index(points);
    // Each point's k nearest into its own slots: the result does not depend on who queried it.
    std::vector<int32_t> nearest(n * size_t(k), -1);
    constexpr size_t kBlock = 4096;
    const size_t blocks = (n + kBlock - 1) / kBlock;
    std::atomic<size_t> next{0};
    std::atomic<bool> stop{false};
    run_on_threads(int(std::min<size_t>(size_t(resolve_threads(options.threads)), blocks)), stop, [&](bool) {
        std::vector<uint32_t> idx;
        std::vector<double> d2;
        for (size_t b; !stop.load(std::memory_order_relaxed) && (b = next.fetch_add(1)) < blocks;)
            for (size_t i = b * kBlock; i < std::min(n, (b + 1) * kBlock); ++i) {
                index.knn(points[i].cast<double>(), k + 1, idx, d2);
                size_t m = 0;
                for (uint32_t j : idx)
                    if (j != i && m < size_t(k)) nearest[i * size_t(k) + m++] = int32_t(j);
            }
    });
    std::vector<std::pair<int32_t, int32_t>> pairs;
    pairs.reserve(2 * nearest.size());
    for (size_t i = 0; i < n; ++i)
        for (size_t m = 0; m < size_t(k); ++m) {
            const int32_t j = nearest[i * size_t(k) + m];
            if (j < 0) continue;
            pairs.emplace_back(int32_t(i), j);
            pairs.emplace_back(j, int32_t(i));
        }
    std::vector<int32_t>().swap(nearest);
    if (options.link_pieces) link_pieces(points, index, k, pairs);
    return from_pairs(n, pairs);
}

std::vector<float> curvature_weights(const std::vector<Vec3f>& points, const SampleGraph& graph, int64_t tiles,
                                     double bend, double max_weight) {
    const size_t n = points.size();
    std::vector<float> weight(n, 1.0f);
    if (n < 8 || tiles < 1) return weight;
    std::vector<Vec3> normal(n, Vec3::Zero());
    double link_sum = 0.0;
    int64_t links = 0;
    for (size_t i = 0; i < n; ++i) {
        const Vec3 p = points[i].cast<double>();
        Vec3 mean = p;
        for (const int32_t* t = graph.begin(i); t != graph.end(i); ++t) mean += points[size_t(*t)].cast<double>();
        const double m = double(graph.end(i) - graph.begin(i) + 1);
        if (m < 4) continue;
        mean /= m;
        Eigen::Matrix3d cov = (p - mean) * (p - mean).transpose();
        for (const int32_t* t = graph.begin(i); t != graph.end(i); ++t) {
            const Vec3 d = points[size_t(*t)].cast<double>() - mean;
            cov += d * d.transpose();
            link_sum += (points[size_t(*t)].cast<double>() - p).norm();
            ++links;
        }
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
        eig.computeDirect(cov);
        if (eig.info() == Eigen::Success && eig.eigenvalues()(1) > 0.0) normal[i] = eig.eigenvectors().col(0).normalized();
    }
    if (links == 0) return weight;
    // The leaves' spacing at uniform weights: the samples' spacing (their mean link) times the
    // square root of the samples per leaf.
    const double spacing = link_sum / double(links) * std::sqrt(double(n) / double(4 * tiles));
    std::vector<double> k(n, 0.0);
    for (size_t i = 0; i < n; ++i) {
        double sum = 0.0;
        int count = 0;
        for (const int32_t* t = graph.begin(i); t != graph.end(i); ++t) {
            const double d = (points[size_t(*t)] - points[i]).cast<double>().norm();
            if (!(d > 0.0) || normal[i].isZero() || normal[size_t(*t)].isZero()) continue;
            sum += normal[i].cross(normal[size_t(*t)]).norm() / d;  // unsigned normals: the sine of their angle
            ++count;
        }
        k[i] = count ? sum / count : 0.0;
    }
    for (size_t i = 0; i < n; ++i) {
        double sum = k[i];
        for (const int32_t* t = graph.begin(i); t != graph.end(i); ++t) sum += k[size_t(*t)];
        const double smooth = sum / double(graph.end(i) - graph.begin(i) + 1);
        weight[i] = float(std::clamp(smooth * spacing / bend, 1.0, max_weight));
    }
    return weight;
}

SampleGraph renumber(const SampleGraph& graph, const std::vector<int32_t>& order) {
    const size_t n = graph.size();
    std::vector<int32_t> position(n);
    for (size_t p = 0; p < n; ++p) position[size_t(order[p])] = int32_t(p);
    SampleGraph g;
    g.offsets.assign(n + 1, 0);
    for (size_t p = 0; p < n; ++p) {
        const size_t i = size_t(order[p]);
        g.offsets[p + 1] = g.offsets[p] + (graph.offsets[i + 1] - graph.offsets[i]);
    }
    g.targets.resize(graph.targets.size());
    for (size_t p = 0; p < n; ++p) {
        int32_t* out = g.targets.data() + g.offsets[p];
        const size_t i = size_t(order[p]);
        size_t m = 0;
        for (const int32_t* t = graph.begin(i); t != graph.end(i); ++t) out[m++] = position[size_t(*t)];
        std::sort(out, out + m);
    }
    return g;
}

int32_t LeafAdjacency::weight(int32_t a, int32_t b) const {
    if (a < 0 || size_t(a) >= graph.size()) return 0;
    const int32_t* lo = graph.begin(size_t(a));
    const int32_t* hi = graph.end(size_t(a));
    const int32_t* it = std::lower_bound(lo, hi, b);
    return it != hi && *it == b ? weights[size_t(it - graph.targets.data())] : 0;
}

LeafAdjacency leaf_adjacency(const SampleGraph& graph, const KdTree& tree) {
    const size_t leaves = tree.leaves.size();
    std::vector<int32_t> leaf_of(graph.size(), -1);
    for (size_t v = 0; v < leaves; ++v) {
        const KdNode& node = tree.nodes[size_t(tree.leaves[v])];
        const int64_t end = tree.leaf_samples.empty() ? node.end : node.begin + tree.leaf_samples[v];
        for (int64_t p = node.begin; p < end; ++p) leaf_of[size_t(p)] = int32_t(v);
    }
    // Crumbs (samples of no leaf's largest piece) take the leaf of the nearest labelled sample
    // along the graph (breadth first, in sample order), so the surface they cover still joins the
    // leaves about it.
    std::vector<int32_t> frontier, next;
    for (size_t p = 0; p < graph.size(); ++p)
        if (leaf_of[p] >= 0) frontier.push_back(int32_t(p));
    if (frontier.size() < graph.size())
        while (!frontier.empty()) {
            next.clear();
            for (int32_t p : frontier)
                for (const int32_t* t = graph.begin(size_t(p)); t != graph.end(size_t(p)); ++t)
                    if (leaf_of[size_t(*t)] < 0) {
                        leaf_of[size_t(*t)] = leaf_of[size_t(p)];
                        next.push_back(*t);
                    }
            frontier.swap(next);
        }
    std::vector<std::pair<int32_t, int32_t>> pairs;
    for (size_t p = 0; p < graph.size(); ++p) {
        const int32_t a = leaf_of[p];
        for (const int32_t* t = graph.begin(p); t != graph.end(p); ++t) {
            const int32_t b = leaf_of[size_t(*t)];
            if (a >= 0 && b >= 0 && a != b) pairs.emplace_back(a, b);  // each link seen from both ends
        }
    }
    std::sort(pairs.begin(), pairs.end());
    LeafAdjacency out;
    out.graph.offsets.assign(leaves + 1, 0);
    for (size_t e = 0; e < pairs.size();) {
        size_t f = e;
        while (f < pairs.size() && pairs[f] == pairs[e]) ++f;
        ++out.graph.offsets[size_t(pairs[e].first) + 1];
        out.graph.targets.push_back(pairs[e].second);
        out.weights.push_back(int32_t(f - e));
        e = f;
    }
    for (size_t v = 0; v < leaves; ++v) out.graph.offsets[v + 1] += out.graph.offsets[v];
    return out;
}

}  // namespace scanquad
