#include "tiles.h"

#include "exceptions.h"
#include "surface_graph.h"

#include <Eigen/Geometry>

namespace scanquad {

std::array<int, 4> smallest_perimeter_order(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
    static constexpr std::array<std::array<int, 4>, 3> orders{{{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 1, 3, 2}}};
    const Vec3* p[4] = {&a, &b, &c, &d};
    int best = 0;
    double best_perimeter = 0.0;
    for (int o = 0; o < 3; ++o) {
        double perimeter = 0.0;
        for (int k = 0; k < 4; ++k) perimeter += (*p[orders[o][k]] - *p[orders[o][(k + 1) % 4]]).norm();
        if (o == 0 || perimeter < best_perimeter) {
            best = o;
            best_perimeter = perimeter;
        }
    }
    return orders[size_t(best)];
}

std::vector<Quad> build_tiles(const KdTree& tree, const std::vector<Vec3>& vertices, const LeafAdjacency* adjacency) {
    static constexpr std::array<std::array<int, 4>, 3> orders{{{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 1, 3, 2}}};
    std::vector<Quad> tiles(tree.tile_nodes.size());
    for (size_t t = 0; t < tiles.size(); ++t) {
        const int32_t v0 = int32_t(4 * t);
        std::array<int, 4> order = smallest_perimeter_order(vertices[size_t(v0)], vertices[size_t(v0 + 1)],
                                                            vertices[size_t(v0 + 2)], vertices[size_t(v0 + 3)]);
        if (adjacency) {
            const auto sides = [&](const std::array<int, 4>& o) {
                int n = 0;
                for (int k = 0; k < 4; ++k) n += adjacency->adjacent(v0 + o[size_t(k)], v0 + o[size_t((k + 1) % 4)]);
                return n;
            };
            int best = sides(order);
            for (const auto& o : orders)  // in their fixed order: the first of the most wins, after the perimeter's
                if (sides(o) > best) {
                    best = sides(o);
                    order = o;
                }
        }
        for (int k = 0; k < 4; ++k) tiles[t][size_t(k)] = v0 + order[size_t(k)];
    }
    return tiles;
}

std::vector<Eigen::AlignedBox3d> tile_bounds(const std::vector<Vec3f>& points, const KdTree& tree) {
    std::vector<Eigen::AlignedBox3d> boxes(tree.tile_nodes.size());
    for (size_t t = 0; t < boxes.size(); ++t) {
        const KdNode& node = tree.nodes[size_t(tree.tile_nodes[t])];
        for (int64_t i = node.begin; i < node.end; ++i) boxes[t].extend(points[size_t(i)].cast<double>());
    }
    return boxes;
}

std::vector<Eigen::AlignedBox3d> tile_frame_bounds(const std::vector<Vec3f>& points, const KdTree& tree,
                                                   std::vector<Eigen::Matrix3d>& frames) {
    frames.clear();
    if (tree.frames.empty()) return tile_bounds(points, tree);
    std::vector<Eigen::AlignedBox3d> boxes(tree.tile_nodes.size());
    frames.resize(boxes.size());
    for (size_t t = 0; t < boxes.size(); ++t) {
        frames[t] = frame_of(tree, tree.tile_nodes[t]);
        const Eigen::Matrix3d Rt = frames[t].transpose();
        const KdNode& node = tree.nodes[size_t(tree.tile_nodes[t])];
        for (int64_t i = node.begin; i < node.end; ++i) boxes[t].extend(Vec3(Rt * points[size_t(i)].cast<double>()));
    }
    return boxes;
}

std::vector<PrincipalBox> tile_principal_boxes(const std::vector<Vec3f>& points, const KdTree& tree) {
    std::vector<PrincipalBox> boxes(tree.tile_nodes.size());
    for (size_t t = 0; t < boxes.size(); ++t) {
        const KdNode& node = tree.nodes[size_t(tree.tile_nodes[t])];
        boxes[t] = principal_box(node.end - node.begin,
                                 [&](int64_t i) -> Vec3 { return points[size_t(node.begin + i)].cast<double>(); });
        boxes[t].grow(0.0, 0.1 * boxes[t].middle_size());
    }
    return boxes;
}

void rectify_tiles(std::vector<Vec3>& vertices, const std::vector<Quad>& tiles, int iterations,
                   const std::vector<Eigen::AlignedBox3d>* bounds, const std::vector<Eigen::Matrix3d>* frames,
                   const std::vector<PrincipalBox>* principal, Progress* progress) {
    const bool oriented = frames && !frames->empty();
    if (oriented && frames->size() != tiles.size())
        throw InvalidInput("rectify_tiles: frames must hold one rotation per tile, or none");
    if (principal && principal->size() != tiles.size())
        throw InvalidInput("rectify_tiles: principal must hold one box per tile");
    for (int it = 0; it < iterations; ++it) {
        for (size_t t = 0; t < tiles.size(); ++t) {
            const Quad& q = tiles[t];
            Vec3& a = vertices[size_t(q[0])];
            Vec3& b = vertices[size_t(q[1])];
            Vec3& c = vertices[size_t(q[2])];
            Vec3& d = vertices[size_t(q[3])];
            const Vec3 g = 0.25 * (a + b + c + d);
            const Vec3 d1 = c - a, d2 = d - b;
            const double l1 = d1.norm(), l2 = d2.norm();
            if (!(l1 > 0.0) || !(l2 > 0.0)) continue;
            const Vec3 u = d1 / l1, w = d2 / l2;
            const Vec3 sum = u + w, diff = u - w;
            if (!(sum.norm() > 1e-12) || !(diff.norm() > 1e-12)) continue;  // parallel diagonals
            // The perpendicular pair symmetric about the diagonals' bisectors.
            const Vec3 p = sum.normalized(), r = diff.normalized();
            const Vec3 u_sq = (p + r).normalized(), w_sq = (p - r).normalized();
            const Vec3 u_new = (u + 0.5 * (u_sq - u)).normalized();
            const Vec3 w_new = (w + 0.5 * (w_sq - w)).normalized();
            const double half = 0.25 * (l1 + l2);  // both diagonals get their mean length
            a = g - half * u_new;
            c = g + half * u_new;
            b = g - half * w_new;
            d = g + half * w_new;
            if (bounds && !(*bounds)[t].isEmpty()) {
                const Eigen::AlignedBox3d& box = (*bounds)[t];
                if (oriented) {
                    const Eigen::Matrix3d& R = (*frames)[t];
                    for (Vec3* p : {&a, &b, &c, &d})
                        *p = R * Vec3(R.transpose() * *p).cwiseMax(box.min()).cwiseMin(box.max());
                } else {
                    for (Vec3* p : {&a, &b, &c, &d}) *p = p->cwiseMax(box.min()).cwiseMin(box.max());
                }
            }
            if (principal)
                for (Vec3* p : {&a, &b, &c, &d}) *p = (*principal)[t].clamp(*p);
        }
        if (progress) progress->update(double(it + 1) / double(iterations));
    }
}

}  // namespace scanquad
