#pragma once
// Section 3.3 of the paper: the four leaves of each tile node form one quad, ordered as the one of
// the three possible quads with the smallest perimeter.
#include "kdtree.h"
#include "principal_box.h"
#include "progress.h"
#include "types.h"

#include <Eigen/Geometry>

namespace scanquad {

struct LeafAdjacency;

//! The cyclic order of corners a, b, c, d (indices 0-3) with the smallest perimeter among
//! (0 1 2 3), (0 2 1 3) and (0 1 3 2); the first of them on ties.
std::array<int, 4> smallest_perimeter_order(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);

//! #T quads, tile t made of vertices 4t..4t+3 (vertex i belongs to tree.leaves[i]). With
//! `adjacency` (surface_graph.h), of the three orders the one with most sides between adjacent
//! leaves, then the smallest perimeter: a tile whose leaves lie in a row keeps its order along the
//! surface.
std::vector<Quad> build_tiles(const KdTree& tree, const std::vector<Vec3>& vertices,
                              const LeafAdjacency* adjacency = nullptr);

//! Section 5.2: `iterations` rounds moving each tile's corners about its centre of gravity
//! towards a square: the diagonals are centred on it and levelled to their mean length, and
//! their angle moves half-way to a right angle each round. Tiles are disjoint, so each vertex moves with its own tile only.
//! With `bounds` (#T boxes), each corner stays inside its tile's box: squaring a tile of a part
//! thinner than a tile (a needle, a finger) would otherwise inflate it.
//! With `frames` too (#T rotations, not empty), box t is in the coordinates of frame t (a point p
//! is inside when frames[t]^T p is), so a tile of an adaptive tree stays in its samples' box
//! along its own axes instead of being pushed along the world axes.
//! With `principal` (#T boxes, tile_principal_boxes), each corner then stays inside box t too: the
//! boxes above are along the tree's axes, loose across a thin part oblique to them.
//! With `progress`, each round reports its fraction (and a cancel lands between rounds).
void rectify_tiles(std::vector<Vec3>& vertices, const std::vector<Quad>& tiles, int iterations,
                   const std::vector<Eigen::AlignedBox3d>* bounds = nullptr,
                   const std::vector<Eigen::Matrix3d>* frames = nullptr,
                   const std::vector<PrincipalBox>* principal = nullptr, Progress* progress = nullptr);

//! #T boxes: the bounding box of each tile node's samples (tile t of tree.tile_nodes).
std::vector<Eigen::AlignedBox3d> tile_bounds(const std::vector<Vec3f>& points, const KdTree& tree);

//! #T boxes: each tile node's samples in their own principal frame, grown by a tenth of the box's
//! middle side (a 1000:1:1 needle in adaptive mode: rectified corners 4.6 radii off its axis
//! without them, 1.9 with them; tests/cpp/tiles_test.cpp).
std::vector<PrincipalBox> tile_principal_boxes(const std::vector<Vec3f>& points, const KdTree& tree);

//! tile_bounds in each tile node's own frame (align="adaptive"): box t bounds R^T p over the
//! tile's samples p, R = frame_of(tree, tile node), and `frames` gets the #T rotations R. For a
//! tree without frames (align="axis") the world boxes of tile_bounds, and `frames` is emptied.
std::vector<Eigen::AlignedBox3d> tile_frame_bounds(const std::vector<Vec3f>& points, const KdTree& tree,
                                                   std::vector<Eigen::Matrix3d>& frames);

}  // namespace scanquad
