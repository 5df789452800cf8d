#pragma once
// Section 4.2 of the paper: incremental fill-up. Open loops are closed one quad at a time, each
// quad spanning three consecutive open edges; a priority queue ordered by the objective of
// equations 5-7 picks the best-formed quad first. Works on any number of open loops at once.
//
// Beyond the paper (issue 8, topology from the data), both off by default:
// - a data term: a candidate quad whose surface lies far from every sample spans empty space (a
//   cap across a tube, a web across a gap) and is weighed down, so data-supported quads close first;
// - bridges (section 6.3, Figure 21, automated): when the best remaining quad spans empty space,
//   two open edges on different stretches of the boundary (or on different loops) that face each
//   other, are close and have samples between them are joined by one bridge quad. A bridge splits
//   a loop in two or merges two loops; every merge adds one handle (genus + 1). Merges can be
//   capped (topology="auto" caps them with the data's own genus estimate, genus_estimate.h).
#include "interconnect.h"
#include "progress.h"
#include "types.h"

namespace scanquad {

struct LeafAdjacency;

struct FillUpOptions {
    double weight_phi = 0.5;    //!< lambda_phi of equation 5 (edge-length ratio term)
    double weight_theta = 0.5;  //!< lambda_theta of equation 5 (opposite-edge angle term); sum 1
    //! Weight of a size term beyond the paper (0: the paper's objective): max(0, |eN| / m - 1),
    //! m the mean edge length before the fill-up. It keeps the last quads from spanning wide gaps.
    double weight_size = 0.0;

    //! #P samples the mesh approximates, in the mesh's coordinates; needed by the data term and
    //! the bridges, ignored otherwise. Must outlive the call.
    const std::vector<Vec3f>* samples = nullptr;
    //! Weight of the data term (0: the paper's objective). A quad is data-supported when d <=
    //! support_ratio * h, d the distance from its centre (or its new edge's midpoint, the larger)
    //! to the nearest sample, h the local leaf size (mean edge length at its corners before the
    //! fill-up), and when it lies along the samples (alignment >= min_alignment). An unsupported
    //! quad costs weight_data * (1 + its excess over both limits) more, so with weight_data >= 1
    //! every supported quad closes first.
    double weight_data = 0.0;
    double support_ratio = 1.0;   //!< see weight_data
    double min_alignment = 0.5;   //!< |cos| between a quad's normal and its nearest samples' normal
    int normal_neighbors = 16;    //!< samples of the least-squares normal about a quad's centre
    bool bridges = false;         //!< join facing open edges by bridge quads (needs `samples`)
    //! Bridges that merge two loops (handles), at most (-1: any). When positive and not reached,
    //! the fill-up is run again with merges sought more eagerly; the run with most handles is kept.
    int64_t max_merges = -1;
    bool merge_on_cost = false;   //!< merges at every bridge search, not only when no supported quad is left
    double bridge_max_gap = 2.5;  //!< bridged edges' midpoints at most this many local leaf sizes apart
    double bridge_min_facing = 0.5;  //!< cosine: each edge's normal towards the other edge
    double bridge_trigger = 0.5;  //!< bridges are sought when the best quad's shape (the paper's objective) costs more, or it is unsupported
    double bridge_clearance = 0.6;  //!< no face centre this many local leaf sizes from a bridge's centre
    double bridge_support_ratio = 0.5;  //!< a bridge's centre and new edges' midpoints this close to samples
    //! The cosine between a bridge's normal and the normals of both bridged edges' faces
    //! must be at least this: a bridge continues the surface (not across a crease or a gap).
    double bridge_min_continuity = 0.3;
    //! A triple's quad whose centre comes this many local leaf sizes close to another loop is
    //! replaced by a bridge of its edges with that loop (a merge), when one is allowed (0: off).
    double bridge_meet = 0.0;
    int samples_per_vertex = 16;  //!< the support tests index at most this many samples per mesh vertex
    //! Closes along the surface (issue 23): first only quads whose new edge joins adjacent leaves
    //! (surface_graph.h; vertex i of the mesh is leaf vertex i) and that face as the faces they
    //! close on; where none is left, bridges whose two new edges join adjacent leaves (a bridge
    //! between loops of two pieces of the interconnection's forest joins them and adds no handle);
    //! only then the levels above. Must outlive the call.
    const LeafAdjacency* adjacency = nullptr;
};

//! Equation 6 for the quad p0 p1 p2 p3 closed by the new edge p3-p0: 4 * | |eN| / perimeter - 1/4 |.
//! 0 for a square; 1 (the worst) when the perimeter is zero.
double fillup_phi(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& p3);

//! Equation 7 for the side edges eL = p1 - p0 and eR = p2 - p3, both taken from the new edge
//! towards the centre edge p1-p2: 0 when parallel, 1 when opposite; 1 for a zero-length side.
double fillup_theta(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& p3);

//! Equation 5: weight_phi * phi + weight_theta * theta.
double fillup_objective(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& p3, const FillUpOptions& options);

struct FillUpStats {
    int64_t quads_added = 0;
    int64_t relaxed = 0;        //!< quads placed with a filter (distinct tiles, fold test) relaxed
    int64_t split_vertices = 0; //!< loops finished by the fallback (one new vertex each)
    int64_t unsupported = 0;    //!< quads added whose surface lies far from every sample
    int64_t bridges_split = 0;  //!< bridges that split one loop in two
    int64_t bridges_merged = 0; //!< bridges that merged two loops of one piece (each adds one handle)
    int64_t pieces_joined = 0;  //!< bridges that merged loops of two pieces (no handle)
    int64_t surface_relaxed = 0;  //!< with adjacency: quads placed by the levels above it (their new edge not along the surface)
};

//! Closes every loop of `loops` (open half-edges of mesh.quads, in face orientation): appends
//! quads, and in the fallback one vertex per loop, to `mesh`. Afterwards the mesh is closed; its
//! genus is that of the input plus stats.bridges_merged, and its pieces (connected components)
//! those of the input less stats.pieces_joined. Throws InvalidInput when the data term or
//! the bridges are asked for without samples.
FillUpStats fill_up(Mesh& mesh, const std::vector<BoundaryLoop>& loops, const FillUpOptions& options,
                    Progress* progress = nullptr);

}  // namespace scanquad
