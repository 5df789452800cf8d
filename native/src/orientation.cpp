#include "orientation.h"

#include "knn.h"
#include "parallel.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <cmath>

namespace scanquad {

namespace {

Vec3 tile_normal(const std::vector<Vec3>& vertices, const Quad& q) {
    const Vec3 m = (vertices[size_t(q[2])] - vertices[size_t(q[0])]).cross(vertices[size_t(q[3])] - vertices[size_t(q[1])]);
    const double len = m.norm();
    return len > 0.0 && std::isfinite(len) ? Vec3(m / len) : Vec3::Zero();
}

// Orients the unit (or zero) normals at `centre` consistently; returns which were reversed.
// `mirror`: compare normals mirrored across the chord's bisecting plane (tile centres, which
// average the noise away); plain dot products otherwise (samples, whose chords carry the noise).
struct Link {
    double cost;  // the distance, then the cost
    int32_t i, j;
};

// Links from point t to its `count` nearest, as (i < j); a link found from both ends comes twice,
// and the spanning forest skips the second.
void add_links(size_t t, const std::vector<uint32_t>& idx, const std::vector<double>& d2, size_t count,
               std::vector<Link>& links) {
    for (size_t m = 0; m < std::min(count, idx.size()); ++m)
        if (idx[m] != t) links.push_back({std::sqrt(d2[m]), int32_t(std::min<size_t>(t, idx[m])), int32_t(std::max<size_t>(t, idx[m]))});
}

std::vector<Link> knn_links(const std::vector<Vec3>& centre, int neighbors) {
    std::vector<Link> links;
    links.reserve(centre.size() * size_t(neighbors));
    const NearestNeighbors index(centre);
    const int k = std::min<int>(neighbors + 1, int(centre.size()));
    std::vector<uint32_t> idx;
    std::vector<double> d2;
    for (size_t t = 0; t < centre.size(); ++t) {
        index.knn(centre[t], k, idx, d2);
        add_links(t, idx, d2, idx.size(), links);
    }
    return links;
}

std::vector<uint8_t> propagate(const std::vector<Vec3>& centre, std::vector<Vec3>& normal, std::vector<Link> links,
                               const OrientationOptions& options, bool mirror) {
    const size_t n = centre.size();
    // Agreement of two normals: with `mirror`, n_i . n_j with n_j mirrored across the plane that
    // bisects the centres' chord (Konig and Gumhold 2009). On a circle through both centres the
    // mirrored normal is n_i itself, so the test stays decisive across creases and thin sheets,
    // where the plain dot product is near 0 or has the wrong sign.
    auto agreement = [&](size_t i, size_t j) {
        if (!mirror) return normal[i].dot(normal[j]);
        Vec3 e = centre[j] - centre[i];
        const double len = e.norm();
        if (!(len > 0.0)) return normal[i].dot(normal[j]);
        e /= len;
        return normal[i].dot(normal[j] - 2.0 * normal[j].dot(e) * e);
    };
    // A link found from both ends comes twice with equal costs; the spanning forest skips the second.
    double total = 0.0;
    for (const Link& l : links) total += l.cost;
    const double scale = !links.empty() && total > 0.0 ? double(links.size()) / total : 1.0;
    for (Link& l : links)  // the least confident links last; the distance term prefers near ones
        l.cost = 1.0 - std::abs(agreement(size_t(l.i), size_t(l.j))) + options.distance_weight * l.cost * scale;
    std::sort(links.begin(), links.end(), [](const Link& x, const Link& y) {
        return x.cost != y.cost ? x.cost < y.cost : x.i != y.i ? x.i < y.i : x.j < y.j;
    });
    // Kruskal's minimum spanning forest.
    std::vector<int32_t> root(n);
    for (size_t t = 0; t < n; ++t) root[t] = int32_t(t);
    auto find = [&](int32_t x) {
        while (root[size_t(x)] != x) x = root[size_t(x)] = root[size_t(root[size_t(x)])];
        return x;
    };
    std::vector<int64_t> start(n + 1, 0);
    std::vector<Link> tree;
    tree.reserve(n);
    for (const Link& l : links) {
        const int32_t a = find(l.i), b = find(l.j);
        if (a == b) continue;
        root[size_t(std::max(a, b))] = std::min(a, b);
        tree.push_back(l);
        ++start[size_t(l.i) + 1], ++start[size_t(l.j) + 1];
    }
    std::vector<Link>().swap(links);
    for (size_t t = 0; t < n; ++t) start[t + 1] += start[t];
    std::vector<int32_t> next(static_cast<size_t>(start[n]));
    {
        std::vector<int64_t> fill(start.begin(), start.end() - 1);
        for (const Link& l : tree) next[size_t(fill[size_t(l.i)]++)] = l.j, next[size_t(fill[size_t(l.j)]++)] = l.i;
    }
    // Each tree of the forest is seeded by its centre of greatest x + y + z, turned towards
    // (1, 1, 1), and its orientation carried along the tree's links.
    std::vector<int32_t> order(n);
    for (size_t t = 0; t < n; ++t) order[t] = int32_t(t);
    std::sort(order.begin(), order.end(), [&](int32_t x, int32_t y) {
        const double sx = centre[size_t(x)].sum(), sy = centre[size_t(y)].sum();
        return sx != sy ? sx > sy : x < y;
    });
    std::vector<uint8_t> done(n, 0), reversed(n, 0);
    std::vector<int32_t> stack;
    for (int32_t seed : order) {
        if (done[size_t(seed)]) continue;
        if (normal[size_t(seed)].sum() < 0.0) normal[size_t(seed)] = -normal[size_t(seed)], reversed[size_t(seed)] = 1;
        done[size_t(seed)] = 1;
        stack.assign(1, seed);
        while (!stack.empty()) {
            const int32_t t = stack.back();
            stack.pop_back();
            for (int64_t e = start[size_t(t)]; e < start[size_t(t) + 1]; ++e) {
                const int32_t u = next[size_t(e)];
                if (done[size_t(u)]) continue;
                done[size_t(u)] = 1;
                if (normal[size_t(u)].squaredNorm() == 0.0) normal[size_t(u)] = normal[size_t(t)];
                else if (agreement(size_t(t), size_t(u)) < 0.0) normal[size_t(u)] = -normal[size_t(u)], reversed[size_t(u)] = 1;
                stack.push_back(u);
            }
        }
    }
    return reversed;
}

int64_t reverse(std::vector<Quad>& tiles, const std::vector<uint8_t>& reversed) {
    int64_t flipped = 0;
    for (size_t t = 0; t < tiles.size(); ++t)
        if (reversed[t]) std::swap(tiles[t][1], tiles[t][3]), ++flipped;
    return flipped;
}

}  // namespace

int64_t orient_tiles(const std::vector<Vec3>& vertices, std::vector<Quad>& tiles, const OrientationOptions& options) {
    const size_t n = tiles.size();
    if (n < 2) return 0;
    std::vector<Vec3> centre(n), normal(n);
    for (size_t t = 0; t < n; ++t) {
        const Quad& q = tiles[t];
        centre[t] = 0.25 * (vertices[size_t(q[0])] + vertices[size_t(q[1])] + vertices[size_t(q[2])] + vertices[size_t(q[3])]);
        normal[t] = tile_normal(vertices, q);
    }
    return reverse(tiles, propagate(centre, normal, knn_links(centre, options.neighbors), options, true));
}

int64_t orient_tiles(const std::vector<Vec3f>& points, const KdTree& tree, const std::vector<Vec3>& vertices,
                     std::vector<Quad>& tiles, const OrientationOptions& options) {
    const size_t n = tiles.size();
    if (n < 2 || tree.tile_nodes.size() != n) return orient_tiles(vertices, tiles, options);
    // An even subsample of every tile's samples, finer than the tiles: samples_per_tile each, fewer
    // (down to 4) where that would exceed max_samples, so that the cost stays bounded.
    const int64_t per_tile = std::clamp<int64_t>(options.max_samples / int64_t(n), 4, options.samples_per_tile);
    std::vector<Vec3> sample;
    std::vector<int32_t> owner;
    sample.reserve(n * size_t(per_tile));
    owner.reserve(n * size_t(per_tile));
    for (size_t t = 0; t < n; ++t) {
        const KdNode& node = tree.nodes[size_t(tree.tile_nodes[t])];
        const int64_t count = node.end - node.begin;
        const int64_t take = std::min<int64_t>(count, per_tile);
        for (int64_t i = 0; i < take; ++i) {
            sample.push_back(points[size_t(node.begin + i * count / take)].cast<double>());
            owner.push_back(int32_t(t));
        }
    }
    if (sample.size() < 4 * n) return orient_tiles(vertices, tiles, options);  // too few samples to be finer
    const std::vector<Vec3> normal = oriented_normals(sample, options);
    // Each tile turns to the side most of its oriented samples face.
    std::vector<double> vote(n, 0.0);
    for (size_t i = 0; i < sample.size(); ++i) {
        const size_t t = size_t(owner[i]);
        vote[t] += normal[i].dot(tile_normal(vertices, tiles[t]));
    }
    std::vector<uint8_t> reversed(n, 0);
    for (size_t t = 0; t < n; ++t) reversed[t] = vote[t] < 0.0;
    return reverse(tiles, reversed);
}

std::vector<Vec3> oriented_normals(const std::vector<Vec3>& sample, const OrientationOptions& options) {
    if (sample.size() < 2) return std::vector<Vec3>(sample.size(), Vec3::Zero());
    // One neighbour query per sample gives both its unsigned normal (least-variance direction of
    // its neighbours) and its links. Blocks of samples go to the threads; each block's links are
    // kept apart and joined in block order, so the result does not depend on the thread count.
    std::vector<Vec3> normal(sample.size());
    const NearestNeighbors index(sample);
    const size_t block = 4096, blocks = (sample.size() + block - 1) / block;
    std::vector<std::vector<Link>> block_links(blocks);
    auto work = [&](size_t b) {
        const int k = std::min<int>(std::max(options.neighbors, options.normal_neighbors) + 1, int(sample.size()));
        std::vector<uint32_t> idx;
        std::vector<double> d2;
        std::vector<Link>& links = block_links[b];
        for (size_t i = b * block; i < std::min(sample.size(), (b + 1) * block); ++i) {
            index.knn(sample[i], k, idx, d2);
            Vec3 mean = Vec3::Zero();
            const size_t m = std::min<size_t>(idx.size(), size_t(options.normal_neighbors) + 1);
            for (size_t a = 0; a < m; ++a) mean += sample[idx[a]];
            mean /= double(m);
            Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
            for (size_t a = 0; a < m; ++a) cov += (sample[idx[a]] - mean) * (sample[idx[a]] - mean).transpose();
            Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
            eig.computeDirect(cov);  // closed form for 3 by 3
            normal[i] = eig.info() == Eigen::Success && eig.eigenvalues()(1) > 0.0 ? Vec3(eig.eigenvectors().col(0).normalized())
                                                                                    : Vec3::Zero();
            add_links(i, idx, d2, size_t(options.neighbors) + 1, links);
        }
    };
    std::atomic<size_t> next_block{0};
    std::atomic<bool> stop{false};
    run_on_threads(int(std::min<size_t>(size_t(resolve_threads(options.threads)), blocks)), stop, [&](bool) {
        for (size_t b; !stop.load(std::memory_order_relaxed) && (b = next_block.fetch_add(1)) < blocks;) work(b);
    });
    std::vector<Link> links;
    size_t total = 0;
    for (const auto& l : block_links) total += l.size();
    links.reserve(total);
    for (auto& l : block_links) {
        links.insert(links.end(), l.begin(), l.end());
        std::vector<Link>().swap(l);
    }
    propagate(sample, normal, std::move(links), options, false);
    return normal;
}

}  // namespace scanquad
