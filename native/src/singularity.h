#pragma once
// Singularity reduction (beyond the paper, which cites Tarini et al. 2010, "Practical quad mesh
// simplification"): local topology operations on the closed quad mesh that lower its valence
// deviation, sum over vertices of (valence - 4)^2.
//
// - edge rotation: the two quads on an edge form a hexagon; the edge is replaced by one of the
//   hexagon's two other diagonals (its ends lose one valence, the new edge's ends gain one);
// - diagonal collapse: a quad is removed by merging two opposite corners (their valences add up
//   minus two, the other two corners lose one);
// - vertex rotation: every edge at a vertex turns one step about it (its edge neighbours lose one
//   valence, its diagonal neighbours gain one);
// - doublet removal: a vertex of valence 2 is removed and its two quads merged;
// - doublet retiling, for the doublets left at the end (mostly next to a valence-3 vertex): the
//   disc of four edges around such a vertex becomes a quad inside a quad, and collapses elsewhere
//   restore the face count (not when more than 15% of the quads are folded: see below).
//
// Each operation is checked to keep the mesh closed, manifold, oriented and quad-only with the
// same genus and components (link conditions; no vertex falls below valence 3), and accepted only
// when it lowers the valence deviation (or, while simplifying to a face count, when it is the
// cheapest collapse left), folds no face, creates no corner worse than the region
// had, and does not move the surface away from the samples nearby. Given the samples' own
// orientation, the operations also remove folded quads (facing against it): they collapse first,
// and an operation that leaves fewer of them is accepted even with worse corners. The retiling is
// tested for the link conditions only: a valence-2 vertex leaves a bad corner whatever its place,
// and the later stages (untangling, smoothing, corner repair) place the new vertices.
#include "progress.h"
#include "smoothing.h"
#include "types.h"
#include "untangle.h"

namespace scanquad {

struct SingularityOptions {
    int max_passes = 60;               //!< sweeps over all faces and edges; stops early when one changes nothing
    double distance_tolerance = 0.02;  //!< allowed increase of the nearby samples' mean distance, in local edge lengths
    bool collapses = true;             //!< allow diagonal collapses (each removes one face)
    //! When > 0: first collapse best-first (lowest valence-deviation change, then shortest diagonal)
    //! until exactly this many faces remain, as quad-mesh simplification does; the later sweeps then
    //! keep the face count (no collapses or doublet removals). 0: collapse only where it helps.
    int64_t target_faces = 0;
    double diagonal_weight = 1.0;      //!< collapse cost per diagonal length, in the quad's mean edge lengths
    //! An operation may not leave a corner whose signed sine is below min(this, the region's worst
    //! before). kBadCornerSine: no new bad corner; lower values trade base corners (which the
    //! subdivision, projection and smoothing mostly repair) for fewer singularities.
    double corner_floor = kBadCornerSine;
    //! The samples' own orientation (untangle.h, oriented_samples), or null. When given, a quad
    //! facing against it (is_folded against the unit sum of the normals of the
    //! reference_neighbors oriented samples nearest to its centre, all turned to the side most
    //! quads agree with, as reference_normals does) counts as folded: while simplifying, folded
    //! quads collapse first (unless more than 15% of the quads are folded: a base too coarse for
    //! the shape, whose folds are no local pleats); an operation on quads of which some are folded is accepted when it
    //! leaves fewer folded ones and the distance test holds, and, unless corner_floor is below
    //! kBadCornerSine (the later stages repair corners, not folds), when its worst corner is no
    //! worse than the region's; any other operation may not fold a quad against it. Must outlive
    //! the call.
    const OrientedSamples* oriented = nullptr;
    int reference_neighbors = 8;
    //! Refuse an operation when more of its new quads meet other faces than its old ones did
    //! (issue 23; the construction along the surface, Options::surface_adjacency).
    bool no_new_intersections = false;
};

struct SingularityStats {
    int64_t rotations = 0, vertex_rotations = 0, collapses = 0;
    int64_t doublets = 0;   //!< vertices of valence 2 removed or retiled
    int64_t faces_before = 0, faces_after = 0;
    int64_t relaxed = 0;    //!< times the simplification relaxed its geometric tests to reach the face count
    int64_t passes = 0;
    int64_t deviation_before = 0, deviation_after = 0;  //!< sum of (valence - 4)^2
    int64_t folded_before = 0, folded_after = 0;        //!< quads facing against options.oriented (0 without it)
    bool reverted = false;  //!< the final check failed and the input mesh was kept (never expected)
};

//! Sum over the vertices of (valence - 4)^2, valence counted as incident faces.
int64_t valence_deviation(const Mesh& mesh);

//! Reduces the singularities of the closed quad mesh in place. `bounds` (#V boxes, see
//! sample_bounds) follows the vertices: a merged vertex gets the union of both boxes. Deterministic.
SingularityStats reduce_singularities(Mesh& mesh, const SampleSurface& surface, std::vector<Box3>& bounds,
                                      const SingularityOptions& options, Progress* progress = nullptr);

}  // namespace scanquad
