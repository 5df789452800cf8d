#pragma once
// Self-intersections: the pairs of faces that intersect and share no vertex (check_mesh's
// `self_intersections`). Bounding-box hierarchies over the faces (Morton-ordered; one for the
// faces of common size, one for the far larger ones), pruned by each triangle's plane, propose
// the candidate pairs; exact triangle-triangle tests on robust orientation predicates
// (triangle_intersection.h) decide them, so the count does not depend on rounding. Not part of
// MeshCheck: the stages call check_mesh in their loops, and this test costs far more.
//
// Decisions, each tested in tests/cpp/self_intersection_test.cpp:
// - Faces are fanned from their first corner into triangles: a quad is split along its 0-2
//   diagonal, as signed_volume and mesh_quality split it, so that every figure measures one surface.
// - Triangles are closed: faces that only touch (a corner on another face, edges that cross at a
//   point, coplanar faces that overlap or share a piece of edge) intersect; a surface that touches
//   itself is not embedded.
// - Zero-area triangles (repeated or collinear corners) are left out: they bound nothing, and a
//   triangle given as the quad (a, b, c, c) keeps its one real triangle.
// - Faces with a non-finite corner are left out; faces that share a vertex never count.
#include "types.h"

#include <array>

namespace scanquad {

using Triangle = std::array<int32_t, 3>;  //!< vertex indices
using FacePair = std::array<int32_t, 2>;  //!< face indices, first < second

struct SelfIntersectionOptions {
    bool list_pairs = false;  //!< also return the pairs, not only their count
    int threads = 1;          //!< worker threads (0: all cores); the same result for any count
};

struct SelfIntersections {
    int64_t count = 0;            //!< face pairs that intersect and share no vertex
    std::vector<FacePair> pairs;  //!< with list_pairs: the #count pairs, in increasing order
};

//! The faces of a polygon mesh indexed for intersection queries: built once, then each query asks
//! which faces one face intersects. The vertices must outlive the index and keep the positions it
//! was built with (a stage that moves vertices builds a new one; the hierarchy's node boxes could
//! be refitted bottom-up instead, as nodes follow their parents).
class FaceIntersectionIndex {
public:
    //! Face f has the corners corners[offsets[f]] ... corners[offsets[f + 1] - 1] (#F + 1
    //! non-decreasing offsets starting at 0), indices into the #V by 3 `vertices`. Throws
    //! InvalidInput for an index out of range or offsets that do not fit.
    FaceIntersectionIndex(const Vec3* vertices, int64_t num_vertices, const int32_t* corners, const int64_t* offsets,
                          int64_t num_faces);
    //! The #F quads (a triangle may be given as (a, b, c, c)).
    FaceIntersectionIndex(const Vec3* vertices, int64_t num_vertices, const Quad* quads, int64_t num_quads);
    //! The #F triangles.
    FaceIntersectionIndex(const Vec3* vertices, int64_t num_vertices, const Triangle* triangles, int64_t num_triangles);

    int64_t num_faces() const { return int64_t(offsets_.size()) - 1; }

    //! Replaces `out` with the faces that intersect face f and share no vertex with it, in
    //! increasing order.
    void intersecting_faces(int32_t f, std::vector<int32_t>& out) const;

    //! Whether any face intersects face f and shares no vertex with it (stops at the first).
    bool intersects_any(int32_t f) const;

private:
    friend SelfIntersections count_self_intersections(const FaceIntersectionIndex&, const SelfIntersectionOptions&);

    struct Box {
        Vec3 lo, hi;
    };
    struct Node {
        Box box;
        int32_t begin = 0, end = 0;  //!< the node's faces: order_[begin, end)
        int32_t right = -1;          //!< the second child (the first is the next node); -1 for a leaf
    };
    struct Tri {
        int32_t v[3];
        int8_t axis;       //!< its projection_axis (zero-area triangles are not kept)
        Vec3 normal;       //!< rounded: any direction serves the slab
        double lo, hi;     //!< the triangle's span along `normal`, widened to cover rounding
    };

    void build(int64_t num_vertices);  //!< checks the corners, then makes the triangles and the hierarchy
    int32_t build_tree(std::vector<int32_t>& faces);
    int32_t build_node(int32_t begin, int32_t end, const uint64_t* key, int32_t base);
    bool box_meets_face(const Box& box, int32_t f) const;
    template <class Visit>
    bool visit_candidates(int32_t f, bool owned_only, Visit&& visit) const;
    bool share_vertex(int32_t f, int32_t g) const;
    bool faces_meet(int32_t f, int32_t g) const;

    const Vec3* vertices_;
    std::vector<int32_t> corners_;
    std::vector<int64_t> offsets_;   //!< #F + 1
    std::vector<Tri> tris_;          //!< each face's fan, face after face
    std::vector<int64_t> tri_start_; //!< #F + 1 offsets into tris_
    std::vector<Box> box_;           //!< #F; empty (lo > hi) for a face left out
    std::vector<uint8_t> large_;     //!< #F; whether the face is in the hierarchy of large faces
    std::vector<int32_t> order_;     //!< the faces in the hierarchies, leaf after leaf
    std::vector<Node> nodes_;        //!< both hierarchies, each node before its children
    int32_t roots_[2] = {-1, -1};    //!< of the faces of common size, and of the far larger ones
};

//! The self-intersections of the faces of `index`.
SelfIntersections count_self_intersections(const FaceIntersectionIndex& index, const SelfIntersectionOptions& options = {});

//! The self-intersections of #F quads over #V vertices (#V by 3, #F by 4).
SelfIntersections count_self_intersections(const Vec3* vertices, int64_t num_vertices, const Quad* quads,
                                           int64_t num_quads, const SelfIntersectionOptions& options = {});

//! The self-intersections of #F triangles over #V vertices (#V by 3, #F by 3).
SelfIntersections count_self_intersections(const Vec3* vertices, int64_t num_vertices, const Triangle* triangles,
                                           int64_t num_triangles, const SelfIntersectionOptions& options = {});

inline SelfIntersections count_self_intersections(const Mesh& mesh, const SelfIntersectionOptions& options = {}) {
    return count_self_intersections(mesh.vertices.data(), int64_t(mesh.vertices.size()), mesh.quads.data(),
                                    int64_t(mesh.quads.size()), options);
}

}  // namespace scanquad
