#pragma once
// Topology from the data, part one (issue 8): the samples are grouped into connected pieces
// before meshing. Two samples are linked when they lie closer than a multiple of the sampling
// density (the median distance to the k-th nearest neighbour), through a grid of cells of half that
// distance; each piece of useful size is meshed on its own, and pieces too small to mesh (stray
// outliers, debris) are dropped and counted. Fragments next to a much larger piece (parts seen
// through a gap in the scan) join it.
#include "pipeline.h"
#include "progress.h"
#include "types.h"

namespace scanquad {

struct ComponentOptions {
    int neighbors = 8;            //!< k: the spacing of a sample is the distance to its k-th neighbour
    double radius_factor = 4.0;   //!< link radius: radius_factor * median spacing
    int64_t min_points = 64;      //!< pieces with fewer samples are debris
    double min_fraction = 0.01;   //!< ... and so are pieces below this share of the largest piece
    int64_t spacing_probes = 50000;  //!< samples (evenly strided) the median spacing is taken from
    double fragment_gap = 4.0;       //!< fragments this many link radii from a larger piece join it (0: never)
    double fragment_fraction = 0.25; //!< ... when they hold fewer than this share of its samples
};

struct Components {
    //! Kept pieces, each a sorted list of indices into the points, ordered by their first index.
    std::vector<std::vector<int64_t>> pieces;
    std::vector<double> area;     //!< estimated surface of each kept piece (from its occupied cells)
    int64_t dropped_pieces = 0;   //!< pieces too small to mesh
    int64_t dropped_points = 0;   //!< their samples
    double spacing = 0.0;         //!< median spacing
    double link_radius = 0.0;     //!< radius_factor * spacing
};

//! Groups the #P `points` into connected pieces. Deterministic. Needs at least 2 points.
Components find_components(const std::vector<Vec3f>& points, const ComponentOptions& options = {},
                           Progress* progress = nullptr);

//! topology="auto": finds the pieces of the points of `view`, meshes each with the pipeline
//! (fill-up data term and bridges on, handles capped by the piece's estimated genus and none when
//! it cannot be estimated, target_faces shared in proportion to the pieces' surface)
//! and returns them as one mesh with one closed component per piece; the report sums the pieces'
//! figures and states the genus and component count found. When no piece is large enough on its
//! own, the whole cloud is meshed as one piece (with a warning); so it is, as "sphere" would, when
//! no piece can be meshed on its own (points duplicated many times over, a flat cloud broken up).
Mesh quad_mesh_components(const PointsView& view, const Options& options, const ProgressFn& progress,
                          Report& report);

}  // namespace scanquad
