#include "surface_graph.h"

#include "knn.h"
#include "parallel.h"

#include <algorithm>
#include <atomic>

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
    return from_pairs(n, pairs);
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
        for (int64_t p = node.begin; p < end; ++p) leaf_of[size_t(p)] = int32_t(v);  // crumbs: of no leaf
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
