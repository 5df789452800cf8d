#pragma once
// Corner repair (beyond the paper): the last optimisation stage. A quad with a reflex or
// near-degenerate corner (signed sine of a corner about the quad's normal below kBadCornerSine) is
// rarely forced by the topology: its vertices can nearly always move so that every quad around
// them is convex and well shaped. The stage moves the vertices of such quads, one at a time, to
// the place on the scan that maximises the worst corner of the quads around them (a max-min
// pattern search in the vertex's tangent plane, then a projection onto the samples' local fit),
// as optimisation-based mesh untangling does (Freitag and Plassmann 2000). Only positions change:
// every guarantee of the mesh holds by construction.
#include "progress.h"
#include "smoothing.h"
#include "types.h"

namespace scanquad {

struct CornerRepairOptions {
    int passes = 12;             //!< passes over the vertices around bad quads (stops early when none is left)
    int directions = 16;         //!< search directions in a vertex's tangent plane
    double first_step = 0.3;     //!< the search's first step, in the vertex's mean edge length
    double max_move = 0.75;      //!< no vertex moves farther than this from where it was, in its mean edge length
    //! A move may leave the mean distance of the samples around the vertex (twice the surface's k
    //! nearest) to the quads near it (sharing a vertex with a quad around it) at most this many
    //! times what it was before the stage.
    double distance_tolerance = 1.05;
    //! When given (#F flags), only the bad quads flagged here seed the passes (and the rings grown
    //! from them): a repair local to one edit of the mesh. Must outlive the call.
    const std::vector<uint8_t>* only = nullptr;
};

struct CornerRepairStats {
    int64_t bad_before = 0;      //!< quads with a bad corner, before the stage
    int64_t bad_after = 0;       //!< and after it
    int64_t moves = 0;           //!< vertex moves kept
    int64_t passes = 0;          //!< passes run
};

//! Repairs the quads of the closed mesh with a corner below kBadCornerSine (min_corner_sine), given
//! the #F faces' `reference` normals (untangle.h, reference_normals: the samples' own orientation).
//! Each pass visits, in index order, the vertices of the bad quads (from the fourth pass on, also
//! those of the quads sharing a vertex with one; from the eighth, two rings). A vertex starts from
//! the best of its place, the neighbours' centroid and the corners that would make each quad around
//! it a parallelogram (all in its tangent plane), then follows a pattern search over
//! options.directions directions, steps options.first_step of its mean edge length halved down to
//! 1/64; the result goes onto `surface`. A vertex stays within options.max_move of its mean edge
//! length and within the radius of its 2k nearest samples (k of `surface`) of where it was before
//! the stage, inside the box of its quads' other corners in its tangent plane, inside the box of
//! those samples and its place before in the samples' principal frame (grown by a tenth), and near
//! a sample (no farther than before, or a quarter of that radius). A move is kept only if the quads around
//! the vertex have no more folded ones (is_folded, untangle.h), then fewer bad ones, or as many and a better
//! worst corner, and if the mean distance of those samples to the quads near the vertex stays
//! within options.distance_tolerance of what it was before the stage. So the count of bad quads
//! never grows. The references stay those given (moves are shorter than an edge). Deterministic; throws
//! InvalidInput on a wrong reference count or options out of range.
CornerRepairStats repair_corners(Mesh& mesh, const SampleSurface& surface, const std::vector<Vec3>& reference,
                                 const CornerRepairOptions& options = {}, Progress* progress = nullptr);

}  // namespace scanquad
