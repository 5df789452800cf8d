#pragma once
// Tile orientation (beyond the paper, whose tile normals are unsigned and whose interconnection
// decides each child's orientation from the one pair of edges it joins): the tiles are oriented
// consistently before interconnection by propagating their normals along a minimum spanning tree
// of their neighbourhood graph (Hoppe et al. 1992, "Surface reconstruction from unorganized
// points"), so that no subtree can end up inside out and fold the surface along a seam.
#include "kdtree.h"
#include "types.h"

namespace scanquad {

struct OrientationOptions {
    int neighbors = 6;             //!< graph: each point's nearest points
    double distance_weight = 0.2;  //!< link cost 1 - |agreement| plus this times its length in mean link
                                   //!< lengths: of equally confident links, the nearer decides
    int samples_per_tile = 16;     //!< sample-level orientation: samples taken from each tile,
    int64_t max_samples = 16384;   //!< fewer (down to 4) when the tiles would take more than this
    int normal_neighbors = 10;     //!< sample-level orientation: neighbours a sample's normal is fitted to
    int threads = 1;               //!< sample-level orientation: worker threads (0: all cores); same result for any count
};

//! Reverses (swaps corners 1 and 3 of) the tiles whose normal, (c - a) x (d - b), disagrees with
//! its neighbour's along a minimum spanning forest of the tiles' k-nearest graph (Kruskal; links
//! ranked by confidence, agreement measured with normals mirrored across the chord's bisecting
//! plane, Konig and Gumhold 2009, so that creases and thin sheets stay decisive). Each tree of the
//! forest is seeded by its tile of greatest centre x + y + z turned towards (1, 1, 1), so a closed
//! piece comes out facing outward. Tiles without a normal follow their neighbours. Returns the
//! number reversed. Deterministic.
int64_t orient_tiles(const std::vector<Vec3>& vertices, std::vector<Quad>& tiles,
                     const OrientationOptions& options = {});

//! The same decided on the samples: an even subsample of each tile's samples (tree.tile_nodes'
//! ranges of `points`) gets normals from its nearest neighbours, oriented along its own spanning
//! tree with plain dot products (a normal fitted to ten samples averages their noise; chords
//! between two samples carry it); each tile then faces where most of its samples do. The
//! subsample is finer than the tiles, so a part thinner than a tile but thicker than the
//! subsample's spacing keeps its two sides apart. Falls back to the tiles alone when there are
//! fewer than 4 samples per tile.
int64_t orient_tiles(const std::vector<Vec3f>& points, const KdTree& tree, const std::vector<Vec3>& vertices,
                     std::vector<Quad>& tiles, const OrientationOptions& options = {});

//! The sample-level orientation on its own: unit normals of the #N `points` (least-variance
//! direction of each point's options.normal_neighbors nearest; zero where degenerate), oriented
//! consistently along the minimum spanning forest of their options.neighbors-nearest graph, each
//! tree seeded by its point of greatest x + y + z turned towards (1, 1, 1). Deterministic for any
//! thread count.
std::vector<Vec3> oriented_normals(const std::vector<Vec3>& points, const OrientationOptions& options = {});

}  // namespace scanquad
