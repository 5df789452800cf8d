#pragma once
// The mesh check behind scanquad.check_mesh, and the outward orientation of a closed mesh.
#include "types.h"

namespace scanquad {

struct MeshCheck {
    int64_t vertices = 0, faces = 0, edges = 0;
    int64_t boundary_edges = 0;          //!< edges with one face
    int64_t nonmanifold_edges = 0;       //!< edges with three or more faces
    int64_t nonmanifold_vertices = 0;    //!< vertices whose faces form more than one fan
    int64_t misoriented_edges = 0;       //!< edges used twice in the same direction
    int64_t degenerate_faces = 0;        //!< faces with a repeated or out-of-range index
    int64_t unused_vertices = 0;
    int64_t nonfinite_vertices = 0;
    int64_t components = 0;              //!< connected components of the faces
    int64_t euler = 0;                   //!< V - E + F
    int64_t genus = -1;                  //!< (2C - euler) / 2 when closed, manifold, oriented; else -1
    double signed_volume = 0.0;
    int64_t valence[3] = {0, 0, 0};      //!< vertices of valence <= 3, 4, >= 5
    bool quads_only = false, all_vertices_used = false, finite = false;
    bool watertight = false, manifold = false, oriented = false, outward = false;
    bool flat = false;                   //!< encloses no volume (a planar cloud's double-sided sheet)
};

//! Checks the #F quads over #V vertices against every guarantee of SPEC.md.
MeshCheck check_mesh(const Vec3* vertices, int64_t num_vertices, const Quad* quads, int64_t num_quads);
inline MeshCheck check_mesh(const Mesh& m) {
    return check_mesh(m.vertices.data(), int64_t(m.vertices.size()), m.quads.data(), int64_t(m.quads.size()));
}

//! Whether `after` is still a closed, manifold, oriented quad mesh with every vertex used, no
//! degenerate face, and the components and genus of `before`: what a topology edit must keep.
inline bool same_topology(const MeshCheck& before, const MeshCheck& after) {
    return after.quads_only && after.all_vertices_used && after.finite && after.watertight && after.manifold &&
           after.oriented && after.degenerate_faces == 0 && before.components == after.components &&
           before.genus == after.genus;
}

//! Signed volume enclosed by the quads (each split along its 0-2 diagonal).
double signed_volume(const Mesh& mesh);

//! Reverses every quad when the signed volume is negative. Returns true if it did.
bool orient_outward(Mesh& mesh);

}  // namespace scanquad
