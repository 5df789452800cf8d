#pragma once
// Catmull-Clark refinement through OpenSubdiv's Far API (TopologyDescriptor,
// TopologyRefinerFactory, PrimvarRefiner), and the projection of the refined vertices onto the
// scan, so that refinement adds detail from the data instead of only rounding the base mesh.
#include "progress.h"
#include "smoothing.h"
#include "types.h"

namespace scanquad {

//! `levels` (0-3) uniform Catmull-Clark levels of the closed quad mesh `base`: #F * 4^levels quads,
//! counter-clockwise like the base's, the base's vertices first (at their smoothed positions).
//! Boundary interpolation is set explicitly (edges only; the meshes are closed). Returns false,
//! leaving `out` untouched, when OpenSubdiv refuses the topology (never expected for our meshes).
bool subdivide_catmull_clark(const Mesh& base, int levels, Mesh& out);

struct ProjectionStats {
    int64_t projected = 0;  //!< vertices moved onto the local fit of the samples
    int64_t reverted = 0;   //!< moves undone because a face would have folded
};

//! Moves every vertex onto `surface` (local fit of its nearest samples), by at most `max_move`
//! times the mean length of its edges; a move that would fold or pinch a face is retried at half,
//! a quarter and an eighth of its length, then undone. own_sheet: onto the sheet on the vertex's
//! own side (its faces' normals; SampleSurface::project), so a thin part's two sheets stay apart.
ProjectionStats project_onto_samples(Mesh& mesh, const SampleSurface& surface, double max_move = 0.5,
                                     Progress* progress = nullptr, bool own_sheet = false);

}  // namespace scanquad
