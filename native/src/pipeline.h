#pragma once
// The whole method, stage after stage: input preparation, kd-tree (3.1, 3.4), leaf vertices (3.2),
// tiles (3.3) and their rectification (5.2), hierarchical interconnection (4.1), fill-up (4.2),
// outward orientation. Owns the progress/cancel callback and fills the report.
#include "progress.h"
#include "types.h"

#include <string>
#include <utility>

namespace scanquad {

struct Options {
    int64_t target_faces = 0;      //!< final face count (nearest achievable); 0: use leaf_size
    int64_t leaf_size = 100;       //!< k of the paper: nodes holding more than k samples split
    bool adaptive = false;         //!< align="adaptive": robust principal axes (paper 5.1)
    int align_depth = 8;           //!< adaptive: nodes down to this depth may re-estimate their axes
    //! adaptive with singularity reduction: axis mode's reduction rules (extra tiles to collapse, the
    //! base corner floor before subdivision), trading flow for regular vertices; align="adaptive_regular".
    bool regular_reduction = false;
    int threads = 0;               //!< kd-tree and leaf fit threads; 0: hardware concurrency
    int rectify_iterations = 0;    //!< tile rectification rounds (paper 5.2)
    int smooth_iterations = 0;     //!< constrained smoothing rounds (paper 5.2)
    int subdivision_levels = 0;    //!< Catmull-Clark levels
    bool reduce_singularities = false;  //!< edge rotations / diagonal collapses before smoothing
    bool project_subdivision = true;    //!< project subdivided vertices onto the samples' local fit
    bool untangle = false;         //!< re-embed folded regions fold-free (untangle.h) before smoothing
    bool repair_corners = false;   //!< last: move the vertices of bad or folded quads until they are well shaped (corners.h)
    //! With untangle, last: where quads are left with a bad corner, the folds at them are relaxed on
    //! the samples (unfold_on_samples), untangled and the corners repaired again; kept if better;
    //! then the same for steep faces where bad quads remain (pipeline.cpp, unfold_pleats).
    bool unfold_pleats = false;
    //! Last: where quads keep a bad corner, their edges are rotated and the corners around them
    //! repaired; a rotation is kept when fewer quads are bad and no more folded (reconnect.h).
    bool reconnect_bad_quads = false;
    double fill_weight_phi = 0.5;  //!< lambda_phi of equation 5
    double fill_weight_theta = 0.5;//!< lambda_theta of equation 5
    double fill_weight_size = 0.0; //!< size term beyond the paper (FillUpOptions::weight_size)
    double interconnect_lambda = 4.0;  //!< lambda of the lambda*m threshold (section 4.1)
    bool topology_auto = false;    //!< topology="auto": data-driven genus and components (issue 8)
    double fill_weight_data = 0.0; //!< weight of the fill-up's data term (0: the paper's objective)
    //! On-surface adjacency (issue 23, surface_graph.h): the kd-tree splits nodes by piece of
    //! surface, and the tiles, the interconnection (a forest) and the fill-up join vertices only
    //! where the samples show them adjacent; the tiles go where the shape bends (curvature
    //! weights), no finer base is simplified back, and every later stage that moves or reconnects
    //! vertices may not add a self-intersection, and projects onto the sheet on the vertex's own
    //! side. Built on an even subsample of at most kSurfaceSamples points; the optimisation
    //! stages use them all. Off, the pipeline is the paper's and the earlier stages' exactly.
    bool surface_adjacency = false;
    bool fill_bridges = false;     //!< bridge quads (handles) in the fill-up; set per piece by "auto"
    int64_t fill_max_merges = -1;  //!< handles the fill-up may add at most (-1: any); set per piece by "auto"
};

struct Report {
    int64_t points = 0;            //!< finite points used
    int64_t points_dropped = 0;    //!< rows with NaN or Inf
    int64_t leaves = 0, tiles = 0, vertices = 0, faces = 0;
    int64_t leaf_plane_fallbacks = 0, leaf_clipped = 0;
    int64_t interconnect_relaxed = 0;   //!< connections that needed relaxed filters
    //! surface_adjacency: disks the interconnection left apart (1: one disk); when the fill-up
    //! could not join them into one closed mesh, the closed pieces it made, and the samples were
    //! meshed by the paper's construction instead (the rest of the report is that run's)
    int64_t interconnect_pieces = 0;
    int64_t fillup_off_surface = 0;     //!< surface_adjacency: fill-up quads whose new edge is not along the surface
    int64_t fillup_pieces_joined = 0;   //!< surface_adjacency: bridges that joined two of those disks
    int64_t fillup_relaxed = 0;         //!< times the distinct-tiles filter was dropped
    int64_t fillup_split_vertices = 0;  //!< loops finished with one new vertex
    bool flipped_outward = false;
    int64_t genus = 0, components = 1;  //!< of the result (by construction in topology="sphere")
    int64_t pieces_dropped = 0, debris_points = 0;  //!< topology="auto": pieces too small to mesh
    int64_t bridges_split = 0, bridges_merged = 0;  //!< fill-up bridges (each merge adds a handle)
    //! topology="auto": handles the samples show (genus_estimate.h), summed over the pieces whose
    //! estimate is known; -1 when none is (open scans). 0 with topology="sphere".
    int64_t genus_estimate = 0;
    int64_t fillup_unsupported = 0;     //!< fill-up quads far from every sample (data term on)
    int64_t singularity_rotations = 0, singularity_vertex_rotations = 0, singularity_collapses = 0, singularity_doublets = 0;
    int64_t singularity_unfolded = 0;   //!< folded quads (against the samples' orientation) the reduction removed
    int64_t tiles_reversed = 0;  //!< tiles turned by the orientation before interconnection
    int64_t untangled_regions = 0;      //!< re-embeddings of folded regions kept, each with fewer folds (untangle.h)
    int64_t folded_faces = 0;           //!< faces found folded before the untangling
    int64_t unfolded_regions = 0;       //!< folds re-embedded on the samples for a second finishing that was kept (unfold_on_samples)
    int64_t reconnected_edges = 0;      //!< edge rotations kept by reconnect_bad_quads
    int64_t corners_bad_before = 0;     //!< quads with a bad corner or folded before the corner repair
    int64_t corners_bad_after = 0;      //!< and after it
    int64_t smoothing_reverted = 0;     //!< smoothing moves undone to keep faces from folding
    int64_t subdivision_reverted = 0;   //!< projections of refined vertices undone (folds)
    std::vector<std::pair<std::string, double>> seconds;  //!< per stage, in order, then "total"
    std::vector<std::string> warnings;
};

//! Meshes the points of `view` with `options`. Throws InvalidInput for unusable input or options
//! and Cancelled when `progress` returns false. Never prints.
Mesh quad_mesh(const PointsView& view, const Options& options, const ProgressFn& progress, Report& report);

}  // namespace scanquad
