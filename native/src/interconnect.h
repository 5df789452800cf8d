#pragma once
// Section 4.1 of the paper: hierarchical interconnection. From the tile level up to the root,
// each node joins the tile sets of its two children with one new quad, built on one open edge of
// each set. The result is one coherent, consistently oriented set of 2T - 1 quads (a disk) whose
// single open loop passes through every vertex once. With a leaf adjacency, a forest of such disks
// (InterconnectOptions::adjacency).
#include "kdtree.h"
#include "progress.h"
#include "types.h"

namespace scanquad {

struct LeafAdjacency;

struct InterconnectOptions {
    double lambda = 4.0;   //!< pairs farther apart than lambda * m are filtered (m: mean tile edge)
    int neighbors = 8;     //!< for each open edge, the nearest edges of the other set considered
    int max_pairs = 64;    //!< of the filtered pairs, the nearest by midpoint distance evaluated
    bool keep_orientation = false;  //!< the tiles come consistently oriented (orient_tiles): join
                                    //!< children as they are, never flip one
    //! Joins only what the surface joins (SPEC, revised by issue 23; needs keep_orientation): the
    //! two new edges of a connecting quad join adjacent leaves (surface_graph.h). A node hands up
    //! a forest of tile sets: pieces its samples do not show adjacent stay apart, and are joined at
    //! an ancestor where they meet, or left to the fill-up (one loop per piece).
    const LeafAdjacency* adjacency = nullptr;
    //! With adjacency: a piece may be reversed to make a join where no join keeps the tiles'
    //! orientation (after every such join). Off, wrongly oriented pieces stay apart.
    bool reverse_pieces = false;
};

//! One open (boundary) half-edge of a loop: from `from` to the next entry's `from`, belonging to
//! quad `face`, in that face's orientation.
struct BoundaryEdge {
    int32_t from = -1;
    int32_t face = -1;
};
using BoundaryLoop = std::vector<BoundaryEdge>;

struct InterconnectResult {
    std::vector<Quad> quads;   //!< #T tiles (some reversed), then the connectors
    //! The open loops, #4T half-edges in all: one (#T-1 connectors, a disk) without adjacency; with
    //! it one per piece of the forest (#T - pieces connectors), each a disk.
    std::vector<BoundaryLoop> loops;
    double mean_edge_length = 0.0;  //!< m: mean edge length of the base tiles
    int64_t relaxed = 0;       //!< connections that needed relaxed filters (with adjacency: pieces reversed to join)
};

//! Outward normal, in the plane of its quad, of the edge a-b of a quad with centroid `centroid`
//! and (unsigned) normal `face_normal` (cross product of the diagonals). Unit length, or zero.
Vec3 edge_normal(const Vec3& a, const Vec3& b, const Vec3& centroid, const Vec3& face_normal);

//! Joins the #T `tiles` (vertex positions `vertices`) along `tree`.
InterconnectResult interconnect(const KdTree& tree, const std::vector<Vec3>& vertices, std::vector<Quad> tiles,
                                const InterconnectOptions& options, Progress* progress = nullptr);

//! Along the surface (issue 23), a tile the interconnection joined to nothing (a piece of one
//! tile: a loop of its own 4 edges) would close on itself as two faces back to back, a piece of its
//! own (the dino's soles). Leaves such tiles out of `joined` (quads and loops; the faces of the
//! loops renumbered), unless they are all there is; `tiles`: #T, the tiles first in
//! joined.quads. Returns how many; their vertices are left unused.
int64_t drop_lone_tiles(InterconnectResult& joined, int64_t tiles);

}  // namespace scanquad
