#pragma once
// Section 3.1 and 3.4 of the paper: the balanced kd-tree of median (quantile) splits, and the
// alignment nodes of section 5.1.
//
// Levels, from the leaves up: leaves (one vertex each), pair nodes (two leaves), tile nodes
// (two pair nodes, four leaves: one quad tile) and, above them, nodes holding T tiles that split
// into floor(T/2) and ceil(T/2) tiles at the matching quantile (SPEC "Resolution"). With T a power
// of two every split is at the median: the paper's balanced tree.
//
// Frames (align="adaptive", section 5.1). Every node splits along one of the three axes of its
// frame: the world axes in the paper's default mode, or, in adaptive mode, the robust principal
// axes (principal_axes.h) of an alignment node. The root is always an alignment node, with the
// full robust principal frame (Figure 18: the result no longer depends on the input's
// orientation). Below it, a node at depth 1..align_depth (tile nodes and above) estimates the
// robust axes of its own samples and turns its inherited frame as little as possible onto the
// well-determined ones (follow_principal_axes: the long axis of a tube segment, the normal of a
// surface patch; directions whose variances differ by less than `distinct_ratio` are left to the
// parent). First, though, it looks at the normal tensor of its samples (SampledNormals, estimated
// once on a subsample of the cloud): when the normals do not change along one direction (the
// axis of a tube, even of a short ring-like piece of it whose covariance is nearly isotropic, or
// the straight direction of a curved patch; `feature_ratio`), that direction is followed first
// (follow_feature_axes), so frames follow a bent tube's centre line down to the tiles. The node
// becomes an alignment node when that turns the frame by more than `realign_degrees`
// (the documented threshold of "where the local shape differs": 5 degrees by default; the
// flow-alignment benchmark on a bent tube is flat between 2 and 10 degrees, and best with
// distinct_ratio 2 among 1.5, 2, 2.5 and 3; with the feature axes it is flat, within 1%, for
// feature_ratio between 2 and 10 and distinct_ratio between 1.5 and 3).
// Otherwise, and always below align_depth and below the tile nodes, a node inherits its parent's
// frame. The split itself is section 3.1's rule in the node's frame: the frame axis of largest
// variance of the projections p . u, split at the quantile by nth_element on p . u; section 3.4's
// rule holds in the tile node's frame (pair nodes share it).
//
// Pieces (issue 23). With a sample graph (surface_graph.h), a node whose samples fall into several
// pieces of surface inside its cell (two ears, a leg and a tail, the two sheets of a thin part) is
// split by piece instead of by a plane: its largest piece on one side, the rest on the other, the
// tiles shared in proportion to the samples (at least one each); pieces below a quarter of a
// tile's samples stay with the largest. A tile node's tile lies on its largest piece: the other
// samples (crumbs of surfaces that mostly lie outside the cell) go last, into its last leaf, and
// each leaf's vertex is fitted to its own largest piece alone (KdTree::leaf_samples).
//
// Threads. Node indices, tile and leaf slots depend only on tile counts (a node with t >= 1
// tiles has 8t - 1 nodes in its subtree), so they are assigned up front and subtrees are built
// in parallel with results identical to one thread, whatever the scheduling.
#include "progress.h"
#include "types.h"

#include <Eigen/Core>

namespace scanquad {

struct SampleGraph;

//! KdNode::axis of a node split by piece (not by a plane).
constexpr int8_t kPieceSplit = 3;

struct KdNode {
    int64_t begin = 0, end = 0;    //!< range of the node's samples in the reordered points
    int32_t child[2] = {-1, -1};   //!< -1 for leaves
    int32_t parent = -1;
    int32_t tiles = 0;             //!< tile nodes in the subtree: 1 for a tile node, 0 below it
    int8_t axis = -1;              //!< split axis, a column of the node's frame (0, 1, 2; world
                                   //!< x, y, z when frame is -1); kPieceSplit; -1 for leaves
    int32_t frame = -1;            //!< index into KdTree::frames; -1: the world axes
};

struct KdTree {
    std::vector<KdNode> nodes;        //!< nodes[0] is the root; parents precede children
    std::vector<int32_t> tile_nodes;  //!< #T tile nodes, left to right
    std::vector<int32_t> leaves;      //!< #4T leaves, left to right: leaves[4t..4t+3] lie under
                                      //!< tile_nodes[t] (first the two of its child 0)
    std::vector<Eigen::Matrix3d> frames;  //!< adaptive mode: each a rotation whose columns are a
                                          //!< node's split axes, in order of first use by node
                                          //!< index (frames[0] is the root's); empty otherwise
    //! With a sample graph: order[p] is the graph index of the point now at p; empty otherwise.
    std::vector<int32_t> order;
    //! With a sample graph: #4T counts, the samples of each leaf's largest piece, which come first
    //! in its range; empty otherwise (a leaf's samples are all its own).
    std::vector<int64_t> leaf_samples;
};

struct KdTreeOptions {
    bool adaptive = false;        //!< align="adaptive": robust principal axes (section 5.1)
    int align_depth = 8;          //!< nodes at depth <= align_depth (root: 0) may re-estimate axes
    double realign_degrees = 5.0;   //!< a node takes its own axes when they turn its frame by more
    double distinct_ratio = 2.0;    //!< variance ratio that makes a principal direction well-determined
    double feature_ratio = 4.0;     //!< normal-tensor eigenvalue ratio that makes a feature axis
                                    //!< (follow_feature_axes); 0: samples' covariance only
    int threads = 1;              //!< worker threads (the caller's included); 0: hardware concurrency
    //! Splits nodes by piece of surface (see "Pieces" above): the symmetric graph over the points
    //! in their order at the call. Must outlive the call.
    const SampleGraph* graph = nullptr;
};

//! True when `id` is an alignment node: it has a frame that its parent does not share.
bool is_alignment_node(const KdTree& tree, int32_t id);

//! Unit split direction of the inner node `id` (its frame's column `axis`), in float64; zero for
//! a node split by piece.
Vec3 split_direction(const KdTree& tree, int32_t id);

//! Rotation whose columns are the axes of node `id`'s frame (identity for the world axes).
Eigen::Matrix3d frame_of(const KdTree& tree, int32_t id);

//! Tile count of the paper's balanced tree: the fewest 2^i leaves (i >= 3) such that no leaf holds
//! more than `leaf_size` of the `points` samples, and no more leaves than samples.
int64_t tiles_for_leaf_size(int64_t points, int64_t leaf_size);

//! Tile count whose closed mesh (F = 4T - 2) is nearest to `target_faces` (T >= 2, a cube).
int64_t tiles_for_target_faces(int64_t target_faces);

//! Builds the tree over `points`, reordering them in place so that each node's samples are
//! contiguous. Requires 2 <= tiles and 4 * tiles <= points.size(). `progress` is called from the
//! calling thread only; an exception in a worker (std::bad_alloc) or from `progress` (Cancelled)
//! stops every thread and reaches the caller. The result does not depend on options.threads.
KdTree build_kdtree(std::vector<Vec3f>& points, int64_t tiles, const KdTreeOptions& options,
                    Progress* progress = nullptr);

//! The paper's default tree (world axes), on one thread.
KdTree build_kdtree(std::vector<Vec3f>& points, int64_t tiles, Progress* progress = nullptr);

//! Axis of largest variance of points[begin, end), skipping `exclude` (-1: none) when another axis
//! has any spread at all (section 3.4: "when a second axis exists").
int largest_variance_axis(const std::vector<Vec3f>& points, int64_t begin, int64_t end, int exclude = -1);

//! The same rule along the columns of the rotation `frame`: the column u maximising the variance
//! of p . u over points[begin, end).
int largest_variance_axis(const std::vector<Vec3f>& points, int64_t begin, int64_t end,
                          const Eigen::Matrix3d& frame, int exclude = -1);

//! Threads to use for a requested count: `requested`, or the hardware concurrency when 0 (1 when
//! unknown), at most 64.
int resolve_threads(int requested);

}  // namespace scanquad
