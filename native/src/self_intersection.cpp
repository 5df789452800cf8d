#include "self_intersection.h"

#include "exceptions.h"
#include "kdtree.h"  // resolve_threads
#include "parallel.h"
#include "triangle_intersection.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <string>

namespace scanquad {
namespace {

constexpr int32_t kLeafFaces = 4;
constexpr double kLargeFace = 4.0;  // a box diagonal this many times the median's is large

// A bound on the rounding of dot products with `normal` of points within `magnitude` of the
// origin in every coordinate: 3 roundings of at most 2^-53 each, times a safety factor of 100.
double dot_rounding(const Vec3& normal, double magnitude) { return 4e-14 * normal.cwiseAbs().sum() * magnitude; }

template <class Box>
double magnitude(const Box& b) {
    return std::max(b.lo.cwiseAbs().maxCoeff(), b.hi.cwiseAbs().maxCoeff());
}

template <class Box>
bool overlap(const Box& x, const Box& y) {  // closed boxes; an empty one meets nothing
    return x.lo.x() <= y.hi.x() && y.lo.x() <= x.hi.x() && x.lo.y() <= y.hi.y() && y.lo.y() <= x.hi.y() &&
           x.lo.z() <= y.hi.z() && y.lo.z() <= x.hi.z();
}

struct TriBox {
    Vec3 lo, hi;
    TriBox(const Vec3& a, const Vec3& b, const Vec3& c) : lo(a.cwiseMin(b).cwiseMin(c)), hi(a.cwiseMax(b).cwiseMax(c)) {}
};

void check_face_count(int64_t faces) {
    if (faces < 0 || faces >= std::numeric_limits<int32_t>::max())
        throw InvalidInput("self-intersections: the face count must be between 0 and 2^31 - 2");
}

std::vector<int64_t> regular_offsets(int64_t faces, int64_t corners_per_face) {
    std::vector<int64_t> offsets(size_t(faces) + 1);
    for (int64_t f = 0; f <= faces; ++f) offsets[size_t(f)] = f * corners_per_face;
    return offsets;
}

}  // namespace

FaceIntersectionIndex::FaceIntersectionIndex(const Vec3* vertices, int64_t num_vertices, const int32_t* corners,
                                             const int64_t* offsets, int64_t num_faces)
    : vertices_(vertices) {
    check_face_count(num_faces);
    for (int64_t f = 0; f < num_faces; ++f)
        if (offsets[f + 1] < offsets[f])
            throw InvalidInput("self-intersections: face " + std::to_string(f) + " has a negative corner count");
    if (offsets[0] != 0) throw InvalidInput("self-intersections: the first face must start at corner 0");
    offsets_.assign(offsets, offsets + num_faces + 1);
    corners_.assign(corners, corners + offsets[num_faces]);
    build(num_vertices);
}

FaceIntersectionIndex::FaceIntersectionIndex(const Vec3* vertices, int64_t num_vertices, const Quad* quads,
                                             int64_t num_quads)
    : vertices_(vertices) {
    check_face_count(num_quads);
    for (int64_t f = 0; f < num_quads; ++f) corners_.insert(corners_.end(), quads[f].begin(), quads[f].end());
    offsets_ = regular_offsets(num_quads, 4);
    build(num_vertices);
}

FaceIntersectionIndex::FaceIntersectionIndex(const Vec3* vertices, int64_t num_vertices, const Triangle* triangles,
                                             int64_t num_triangles)
    : vertices_(vertices) {
    check_face_count(num_triangles);
    for (int64_t f = 0; f < num_triangles; ++f)
        corners_.insert(corners_.end(), triangles[f].begin(), triangles[f].end());
    offsets_ = regular_offsets(num_triangles, 3);
    build(num_vertices);
}

void FaceIntersectionIndex::build(int64_t num_vertices) {
    for (const int32_t c : corners_)
        if (c < 0 || c >= num_vertices)
            throw InvalidInput("self-intersections: a face refers to vertex " + std::to_string(c) + ", but there are only " +
                               std::to_string(num_vertices) + " vertices: give indices from 0 to #vertices - 1");
    const int32_t faces = int32_t(num_faces());
    const double inf = std::numeric_limits<double>::infinity();
    tri_start_.assign(size_t(faces) + 1, 0);
    box_.assign(size_t(faces), Box{Vec3::Constant(inf), Vec3::Constant(-inf)});
    tris_.reserve(corners_.size());
    std::vector<int32_t> live;  // the faces with a triangle to meet
    for (int32_t f = 0; f < faces; ++f) {
        const int32_t* c = corners_.data() + offsets_[size_t(f)];
        const int64_t n = offsets_[size_t(f) + 1] - offsets_[size_t(f)];
        bool finite = true;
        for (int64_t i = 0; i < n; ++i) finite = finite && vertices_[c[i]].allFinite();
        if (finite)
            for (int64_t i = 1; i + 1 < n; ++i) {
                const Vec3 &a = vertices_[c[0]], &b = vertices_[c[i]], &d = vertices_[c[i + 1]];
                const int axis = projection_axis(a, b, d);
                if (axis < 0) continue;
                Tri t{{c[0], c[i], c[i + 1]}, int8_t(axis), (b - a).cross(d - a), 0.0, 0.0};
                const double ta = t.normal.dot(a), tb = t.normal.dot(b), td = t.normal.dot(d);
                const double slack = dot_rounding(t.normal, std::max({a.cwiseAbs().maxCoeff(), b.cwiseAbs().maxCoeff(),
                                                                      d.cwiseAbs().maxCoeff()}));
                t.lo = std::min({ta, tb, td}) - slack;
                t.hi = std::max({ta, tb, td}) + slack;
                tris_.push_back(t);
            }
        tri_start_[size_t(f) + 1] = int64_t(tris_.size());
        if (tri_start_[size_t(f) + 1] == tri_start_[size_t(f)]) continue;  // nothing to meet
        Box& b = box_[size_t(f)];
        for (int64_t i = 0; i < n; ++i) {
            b.lo = b.lo.cwiseMin(vertices_[c[i]]);
            b.hi = b.hi.cwiseMax(vertices_[c[i]]);
        }
        live.push_back(f);
    }
    // Faces whose box is far larger than most (webs across a gap, slivers) get a hierarchy of
    // their own: among the others they would swell the boxes of every node above them.
    std::vector<double> size(live.size());
    for (size_t i = 0; i < live.size(); ++i) size[i] = (box_[size_t(live[i])].hi - box_[size_t(live[i])].lo).norm();
    std::vector<double> sorted = size;
    std::nth_element(sorted.begin(), sorted.begin() + ptrdiff_t(sorted.size() / 2), sorted.end());
    const double large = sorted.empty() ? 0.0 : kLargeFace * sorted[sorted.size() / 2];
    std::vector<int32_t> common, larger;
    large_.assign(size_t(faces), 0);
    for (size_t i = 0; i < live.size(); ++i) {
        (size[i] > large ? larger : common).push_back(live[i]);
        large_[size_t(live[i])] = size[i] > large;
    }
    nodes_.reserve(2 * live.size());
    order_.reserve(live.size());
    roots_[0] = build_tree(common);
    roots_[1] = build_tree(larger);
}

namespace {

uint64_t spread_bits(uint64_t x) {  // the low 21 bits of x to every third bit
    x &= 0x1fffff;
    x = (x | x << 32) & 0x1f00000000ffffULL;
    x = (x | x << 16) & 0x1f0000ff0000ffULL;
    x = (x | x << 8) & 0x100f00f00f00f00fULL;
    x = (x | x << 4) & 0x10c30c30c30c30c3ULL;
    x = (x | x << 2) & 0x1249249249249249ULL;
    return x;
}

}  // namespace

// Orders the faces along a Morton curve of their box centres (ties by face index, so that the
// hierarchy is the same on every run) and appends them to order_ under a new root; -1 for none.
int32_t FaceIntersectionIndex::build_tree(std::vector<int32_t>& faces) {
    if (faces.empty()) return -1;
    Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
    for (const int32_t f : faces) {
        const Vec3 c = 0.5 * (box_[size_t(f)].lo + box_[size_t(f)].hi);
        lo = lo.cwiseMin(c), hi = hi.cwiseMax(c);
    }
    const double cells = double((1 << 21) - 1);
    std::vector<std::pair<uint64_t, int32_t>> keyed(faces.size());
    for (size_t i = 0; i < faces.size(); ++i) {
        const Vec3 c = 0.5 * (box_[size_t(faces[i])].lo + box_[size_t(faces[i])].hi);
        uint64_t key = 0;
        for (int k = 0; k < 3; ++k) {
            const double t = hi[k] > lo[k] ? (c[k] - lo[k]) / (hi[k] - lo[k]) * cells : 0.0;
            key |= spread_bits(uint64_t(t >= 0.0 ? std::min(t, cells) : 0.0)) << k;  // NaN (overflow): 0
        }
        keyed[i] = {key, faces[i]};
    }
    std::sort(keyed.begin(), keyed.end());
    const int32_t begin = int32_t(order_.size());
    std::vector<uint64_t> keys(keyed.size());
    for (size_t i = 0; i < keyed.size(); ++i) {
        order_.push_back(keyed[i].second);
        keys[i] = keyed[i].first;
    }
    return build_node(begin, int32_t(order_.size()), keys.data(), begin);
}

// A node over order_[begin, end), whose Morton keys are key[begin - base, end - base): split
// where the highest bit in which the keys differ turns to 1 (the middle of the cell they share),
// in the middle when they are all equal; its box the union of its children's.
int32_t FaceIntersectionIndex::build_node(int32_t begin, int32_t end, const uint64_t* key, int32_t base) {
    const int32_t id = int32_t(nodes_.size());
    nodes_.emplace_back();
    nodes_[size_t(id)].begin = begin;
    nodes_[size_t(id)].end = end;
    Box box;
    if (end - begin <= kLeafFaces) {
        box = box_[size_t(order_[size_t(begin)])];
        for (int32_t i = begin + 1; i < end; ++i) {
            box.lo = box.lo.cwiseMin(box_[size_t(order_[size_t(i)])].lo);
            box.hi = box.hi.cwiseMax(box_[size_t(order_[size_t(i)])].hi);
        }
    } else {
        int32_t mid = begin + (end - begin) / 2;
        const uint64_t differ = key[begin - base] ^ key[end - 1 - base];
        if (differ != 0) {
            const uint64_t bit = uint64_t(1) << (63 - __builtin_clzll(differ));
            mid = base + int32_t(std::partition_point(key + (begin - base), key + (end - base),
                                                      [&](uint64_t k) { return !(k & bit); }) - key);
        }
        build_node(begin, mid, key, base);
        const int32_t right = build_node(mid, end, key, base);
        nodes_[size_t(id)].right = right;
        const Box &a = nodes_[size_t(id) + 1].box, &b = nodes_[size_t(right)].box;
        box = Box{a.lo.cwiseMin(b.lo), a.hi.cwiseMax(b.hi)};
    }
    nodes_[size_t(id)].box = box;
    return id;
}

// Whether the box reaches the slab of one of f's triangles: a box that lies beyond a triangle's
// slab along its normal cannot meet it (the normal separates them). Conservative: the slabs and
// the box's span are widened by a bound on their rounding.
bool FaceIntersectionIndex::box_meets_face(const Box& box, int32_t f) const {
    const Vec3 centre = 0.5 * (box.lo + box.hi), half = 0.5 * (box.hi - box.lo);
    const double m = magnitude(box);
    for (int64_t i = tri_start_[size_t(f)]; i < tri_start_[size_t(f) + 1]; ++i) {
        const Tri& t = tris_[size_t(i)];
        const double c = t.normal.dot(centre), r = t.normal.cwiseAbs().dot(half);
        const double slack = dot_rounding(t.normal, m) + 4e-16 * r;
        if (c - r - slack <= t.hi && c + r + slack >= t.lo) return true;
    }
    return false;
}

bool FaceIntersectionIndex::share_vertex(int32_t f, int32_t g) const {
    for (int64_t i = offsets_[size_t(f)]; i < offsets_[size_t(f) + 1]; ++i)
        for (int64_t j = offsets_[size_t(g)]; j < offsets_[size_t(g) + 1]; ++j)
            if (corners_[size_t(i)] == corners_[size_t(j)]) return true;
    return false;
}

bool FaceIntersectionIndex::faces_meet(int32_t f, int32_t g) const {
    for (int64_t i = tri_start_[size_t(f)]; i < tri_start_[size_t(f) + 1]; ++i) {
        const Tri& s = tris_[size_t(i)];
        const Vec3 &a0 = vertices_[s.v[0]], &a1 = vertices_[s.v[1]], &a2 = vertices_[s.v[2]];
        const TriBox abox(a0, a1, a2);
        for (int64_t j = tri_start_[size_t(g)]; j < tri_start_[size_t(g) + 1]; ++j) {
            const Tri& t = tris_[size_t(j)];
            const Vec3 &b0 = vertices_[t.v[0]], &b1 = vertices_[t.v[1]], &b2 = vertices_[t.v[2]];
            if (overlap(abox, TriBox(b0, b1, b2)) && triangles_meet(a0, a1, a2, s.axis, b0, b1, b2, t.axis)) return true;
        }
    }
    return false;
}

// Calls visit(g) for the faces g that may meet f (their boxes meet, neither lies beyond the
// other's slabs) and share no vertex with f, until visit returns false; returns false when it was
// stopped. With owned_only, only the pairs f owns, so that each pair is visited from one of its
// faces: a large face owns its pairs with the faces of common size, and of two faces of a kind
// the first owns the pair.
template <class Visit>
bool FaceIntersectionIndex::visit_candidates(int32_t f, bool owned_only, Visit&& visit) const {
    if (f < 0 || f >= num_faces())
        throw InvalidInput("self-intersections: no face " + std::to_string(f) + " among " +
                           std::to_string(num_faces()));
    const Box& box = box_[size_t(f)];
    if (!(box.lo.x() <= box.hi.x())) return true;
    const int kind = large_[size_t(f)];
    for (int tree = 0; tree < 2; ++tree) {
        if (roots_[tree] < 0 || (owned_only && kind == 0 && tree == 1)) continue;
        const bool later_only = owned_only && kind == tree;
        int32_t stack[128];  // depth <= 63 key bits + log2(2^31) equal keys
        int depth = 0;
        stack[depth++] = roots_[tree];
        while (depth > 0) {
            const Node& node = nodes_[size_t(stack[--depth])];
            // Slabs cut a large face's search to the nodes about its planes; a face of common
            // size would spend more on the test than it saves.
            if (!overlap(node.box, box) || (kind == 1 && !box_meets_face(node.box, f))) continue;
            if (node.right >= 0) {
                stack[depth++] = node.right;
                stack[depth++] = int32_t(&node - nodes_.data()) + 1;
                continue;
            }
            for (int32_t i = node.begin; i < node.end; ++i) {
                const int32_t g = order_[size_t(i)];
                if (g == f || (later_only && g < f) || !overlap(box_[size_t(g)], box) || share_vertex(f, g) ||
                    !box_meets_face(box_[size_t(g)], f) || !box_meets_face(box, g))
                    continue;
                if (!visit(g)) return false;
            }
        }
    }
    return true;
}

void FaceIntersectionIndex::intersecting_faces(int32_t f, std::vector<int32_t>& out) const {
    out.clear();
    visit_candidates(f, false, [&](int32_t g) {
        if (faces_meet(f, g)) out.push_back(g);
        return true;
    });
    std::sort(out.begin(), out.end());
}

bool FaceIntersectionIndex::intersects_any(int32_t f) const {
    return !visit_candidates(f, false, [&](int32_t g) { return !faces_meet(f, g); });
}

SelfIntersections count_self_intersections(const FaceIntersectionIndex& index, const SelfIntersectionOptions& options) {
    const int64_t faces = index.num_faces();
    const int64_t block = 2048, blocks = (faces + block - 1) / block;
    std::vector<SelfIntersections> found(static_cast<size_t>(blocks));
    std::atomic<int64_t> next{0};
    std::atomic<bool> stop{false};
    run_on_threads(int(std::min<int64_t>(resolve_threads(options.threads), std::max<int64_t>(blocks, 1))), stop, [&](bool) {
        for (int64_t b; !stop.load(std::memory_order_relaxed) && (b = next.fetch_add(1)) < blocks;) {
            SelfIntersections& mine = found[size_t(b)];
            for (int32_t f = int32_t(b * block); f < int32_t(std::min(faces, (b + 1) * block)); ++f)
                index.visit_candidates(f, true, [&](int32_t g) {
                    if (index.faces_meet(f, g)) {
                        ++mine.count;
                        if (options.list_pairs) mine.pairs.push_back({std::min(f, g), std::max(f, g)});
                    }
                    return true;
                });
        }
    });
    SelfIntersections all;
    for (SelfIntersections& s : found) {
        all.count += s.count;
        all.pairs.insert(all.pairs.end(), s.pairs.begin(), s.pairs.end());
    }
    std::sort(all.pairs.begin(), all.pairs.end());
    return all;
}

SelfIntersections count_self_intersections(const Vec3* vertices, int64_t num_vertices, const Quad* quads,
                                           int64_t num_quads, const SelfIntersectionOptions& options) {
    return count_self_intersections(FaceIntersectionIndex(vertices, num_vertices, quads, num_quads), options);
}

SelfIntersections count_self_intersections(const Vec3* vertices, int64_t num_vertices, const Triangle* triangles,
                                           int64_t num_triangles, const SelfIntersectionOptions& options) {
    return count_self_intersections(FaceIntersectionIndex(vertices, num_vertices, triangles, num_triangles), options);
}

}  // namespace scanquad
