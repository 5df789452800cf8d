#pragma once
// On-surface adjacency (issue 23, beyond the paper). The samples' k-nearest-neighbour graph tells
// which samples are near along the surface, not merely in space: the sampling is much finer than
// the kd-tree's cells, so two sheets of a thin part, two ears or a leg and a tail that share a
// cell are separate in the graph (CGAL's bunny, armadillo and elephant at 100k area-uniform
// samples: no sample has one of the other side among its 10 nearest). From it:
// - the pieces of surface inside a kd-tree node (the tree splits a node holding several by piece,
//   kdtree.h), and
// - the adjacency of the leaves: two leaf vertices are adjacent when links join their samples.
//   The interconnection and the fill-up join vertices only along it (interconnect.h, fillup.h),
//   so no quad spans empty space.
#include "kdtree.h"
#include "types.h"

#include <vector>

namespace scanquad {

struct SampleGraphOptions {
    int neighbors = 8;  //!< k: each sample is linked to its k nearest (and they to it)
    int threads = 1;    //!< worker threads (0: hardware concurrency); the graph does not depend on it
    bool link_pieces = true;  //!< link the pieces the k nearest leave apart (sample_graph)
};

//! A symmetric graph over #P points in compressed rows: the neighbours of point i are
//! targets[offsets[i] .. offsets[i + 1]), ascending.
struct SampleGraph {
    std::vector<int64_t> offsets;  //!< #P + 1
    std::vector<int32_t> targets;
    size_t size() const { return offsets.empty() ? 0 : offsets.size() - 1; }
    const int32_t* begin(size_t i) const { return targets.data() + offsets[i]; }
    const int32_t* end(size_t i) const { return targets.data() + offsets[i + 1]; }
};

//! The symmetric k-nearest-neighbour graph of the #P `points` (i and j linked when either is among
//! the other's k nearest), with link_pieces its pieces linked into one where a sample outside each is found (each
//! piece but the largest to its nearest outsider): the cloud's pieces are told apart before
//! (topology "auto"), not here. Deterministic for any thread count.
SampleGraph sample_graph(const std::vector<Vec3f>& points, const SampleGraphOptions& options = {});

//! Sampling weights for a tree of `tiles` tiles over the #P `points` (issue 23: with a fixed face
//! budget, the extra tiles go where the shape is thin or curved, not to flat regions): each
//! point's normal is fitted to it and its graph neighbours, its curvature k is the mean turn of
//! the normals to its neighbours per unit of distance (averaged once over its neighbours), and its
//! weight is max(1, min(max_weight, k e / bend)), e the leaves' spacing the tiles give at uniform
//! weights. The tree splits at weighted quantiles (KdTreeOptions::weights), so a region's share
//! of leaves grows with its curvature once a leaf would bend by more than `bend` radians.
std::vector<float> curvature_weights(const std::vector<Vec3f>& points, const SampleGraph& graph, int64_t tiles,
                                     double bend = 0.5, double max_weight = 8.0);

//! The same graph with its points renumbered: point i of the result is point order[i] of `graph`
//! (`order`: a permutation of 0..#P-1, as the kd-tree leaves it).
SampleGraph renumber(const SampleGraph& graph, const std::vector<int32_t>& order);

//! Leaf adjacency: a symmetric graph over the #4T leaf vertices (vertex i is tree.leaves[i]) of a
//! tree built over the points of `graph` (in the tree's order): vertices are linked when a link of
//! `graph` joins a sample of one leaf to a sample of the other (of its largest piece, with
//! tree.leaf_samples; the other samples count for the leaf nearest along the graph); `weights`
//! (one per target) counts those links.
struct LeafAdjacency {
    SampleGraph graph;
    std::vector<int32_t> weights;
    //! Links between the samples of vertices a and b (0: not adjacent).
    int32_t weight(int32_t a, int32_t b) const;
    bool adjacent(int32_t a, int32_t b) const { return weight(a, b) > 0; }
};

LeafAdjacency leaf_adjacency(const SampleGraph& graph, const KdTree& tree);

}  // namespace scanquad
