#pragma once
// Disjoint sets over the indices 0..n-1 (path halving); the smallest index of a set is its root,
// so the roots do not depend on the order of the unions.
#include <algorithm>
#include <cstddef>
#include <numeric>
#include <vector>

namespace scanquad {

template <typename Index>
struct UnionFind {
    std::vector<Index> parent;
    explicit UnionFind(size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), Index(0)); }
    Index find(Index x) {
        while (parent[size_t(x)] != x) x = parent[size_t(x)] = parent[size_t(parent[size_t(x)])];
        return x;
    }
    void unite(Index a, Index b) {
        a = find(a);
        b = find(b);
        if (a != b) parent[size_t(std::max(a, b))] = std::min(a, b);
    }
};

}  // namespace scanquad
