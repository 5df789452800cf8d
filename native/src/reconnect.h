#pragma once
// Reconnection of bad quads (beyond the paper): the last stage, for quads with a bad corner that
// moving vertices did not mend because the connectivity forces it (a sliver next to a quad folded
// right over, a quad twisted about a thin tube, a tangle on a cap). Each edge of such a quad is
// rotated both ways in turn (the two quads on it form a hexagon; the edge becomes one of its two
// other diagonals, as in the singularity reduction), and the corners of the quads about the two
// new ones are repaired (corners.h). The best try (fewest bad quads in the mesh, then fewest
// folded, then the lowest valence deviation) is kept if it has fewer bad quads than the mesh, no
// more folded ones (against the samples' orientation), the mesh's guarantees, genus and
// components, and leaves the samples' mean distance within a bound. Rounds repeat over the bad
// quads left. The face count never changes; each kept rotation makes up to four vertices irregular.
#include "progress.h"
#include "smoothing.h"
#include "types.h"
#include "untangle.h"

namespace scanquad {

struct ReconnectOptions {
    int rounds = 4;                //!< rounds over the bad quads left (stops early when one keeps nothing)
    int reference_neighbors = 8;   //!< oriented samples nearest to a face's centre that give its side
    //! The samples' mean distance to the mesh (surface_distance on an even subsample of at most
    //! 200000) may grow by at most this fraction over the stage (below 0: it must shrink by that
    //! much); infinite: no bound, and no distance is computed.
    double max_distance_growth = 0.05;
    //! Nothing is rotated when more than this share of the quads is folded (facing against the
    //! samples' orientation): the base is then too coarse for the shape, and each rotation trades
    //! regular vertices for little (the hippo at 500 faces, quality preset: 23% folded; its 4 bad
    //! quads went to 0, its valence-4 vertices from 92.0% to 88.8%).
    double max_folded_share = 0.15;
    //! Refuse a rotation that adds a self-intersection (issue 23; Options::surface_adjacency).
    bool no_new_intersections = false;
};

struct ReconnectStats {
    int64_t bad_before = 0, bad_after = 0;   //!< quads with a corner below kBadCornerSine
    int64_t tried = 0;                       //!< rotations tried (topologically valid)
    int64_t kept = 0;                        //!< rotations kept
    int64_t refused_intersections = 0;       //!< tries refused for a self-intersection they add
    int64_t folded = 0;                      //!< folded quads before the stage
    double mean_before = 0.0, mean_after = 0.0;  //!< the samples' mean distance (0 without a bound)
    bool reverted = false;  //!< the samples ended farther than the bound: the stage was undone
};

//! Rotates edges of the bad quads of the closed quad mesh in place (see above), given the samples'
//! own orientation `oriented` (oriented_samples). The distance bound is checked on each try from
//! the samples near the change, and exactly at the end (the whole stage is undone, `reverted`, if
//! that fails). Deterministic; throws InvalidInput on options out of range or a wrong normal count.
ReconnectStats reconnect_bad_quads(Mesh& mesh, const SampleSurface& surface, const OrientedSamples& oriented,
                                   const ReconnectOptions& options = {}, Progress* progress = nullptr);

}  // namespace scanquad
