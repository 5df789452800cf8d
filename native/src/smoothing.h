#pragma once
// Section 5.2 of the paper, second step: constrained smoothing. After the fill-up the vertices
// relax with respect to their mesh neighbourhood (tangential relaxation) but stay constrained by
// their affiliated samples: each vertex is put back onto a local fit of the samples near it and
// kept inside the bounding box of its own samples. The topology is not changed.
//
// Also here: the local fit of the samples (used by the smoothing, the singularity reduction and
// the projection of subdivided vertices) and the measures the benchmark reports.
#include "kdtree.h"
#include "knn.h"
#include "progress.h"
#include "types.h"

#include <Eigen/Geometry>

namespace scanquad {

using Box3 = Eigen::AlignedBox3d;

//! The surface of the samples, locally: the weighted least-squares plane of the k samples nearest
//! to a query (Gaussian weights over the neighbourhood's radius), refined by a weighted quadratic
//! height field over that plane: one step of a moving least-squares projection. The samples must
//! outlive it.
class SampleSurface {
public:
    explicit SampleSurface(const std::vector<Vec3f>& samples, int k = 24);

    //! `p` projected onto the local fit of its k nearest samples; `normal` (if given) gets the
    //! fit's unit normal (unsigned). Returns false, leaving `out` = `p`, when the fit is
    //! degenerate (fewer than 3 samples, or all of them on one line).
    //! With `side` (the outward normal of the surface being projected, at p): where the samples
    //! form two sheets (a part thinner than the neighbourhood: their offsets along the fit's normal
    //! fall into two groups a gap apart), only the sheet farther along `side` is fitted, so the
    //! two sides of an ear or a fin are projected each onto its own.
    bool project(const Vec3& p, Vec3& out, Vec3* normal = nullptr, const Vec3* side = nullptr) const;

    //! Distance from `p` to its nearest sample.
    double nearest_distance(const Vec3& p) const;

    //! The k nearest samples to `p`.
    void nearest(const Vec3& p, int k, std::vector<uint32_t>& indices) const;

    const std::vector<Vec3f>& samples() const { return samples_; }
    int k() const { return k_; }

private:
    const std::vector<Vec3f>& samples_;
    NearestNeighbors index_;
    int k_;
};

//! The corner quality of quad `q`: the smallest, over its four corners, of the signed sine of the
//! corner angle measured about the quad's normal (cross product of its diagonals). 1 for a square;
//! negative for a reflex (concave) or folded corner; near 0 for a degenerate one (angle near 0 or
//! 180 degrees). -1 when the quad has no normal (zero-area diagonals).
double min_corner_sine(const std::vector<Vec3>& vertices, const Quad& q);
//! The same about a given unit `normal` (the quad's own, computed once by a caller that needs it
//! too); -1 when it is zero.
double min_corner_sine(const std::vector<Vec3>& vertices, const Quad& q, const Vec3& normal);

//! Corners whose signed sine is below this count as reflex or near-degenerate (about 10 degrees
//! off straight or flat).
constexpr double kBadCornerSine = 0.17364817766693033;  // sin(10 degrees)

//! The quads of `mesh` with a corner below kBadCornerSine.
inline int64_t count_bad_quads(const Mesh& mesh) {
    int64_t n = 0;
    for (const Quad& q : mesh.quads) n += min_corner_sine(mesh.vertices, q) < kBadCornerSine;
    return n;
}

//! Centre of quad `q`: the mean of its corners.
inline Vec3 quad_centre(const std::vector<Vec3>& v, const Quad& q) {
    return 0.25 * (v[size_t(q[0])] + v[size_t(q[1])] + v[size_t(q[2])] + v[size_t(q[3])]);
}

//! Unit normal of quad `q` (cross product of its diagonals), or zero.
Vec3 quad_normal(const std::vector<Vec3>& vertices, const Quad& q);

struct SmoothingOptions {
    int iterations = 0;      //!< rounds of relaxation
    double step = 0.5;       //!< fraction of the way to the neighbours' centroid each round
    bool own_sheet = false;  //!< project onto the sheet on the vertex's own side (SampleSurface::project)
    bool no_new_intersections = false;  //!< see smooth_constrained
};

struct SmoothingStats {
    int64_t reverted = 0;    //!< vertex moves undone because a good face would have folded
    int64_t rounds = 0;      //!< rounds applied (fewer than asked when none could keep the distance)
    bool undone = false;     //!< the rounds raised the samples' mean distance to the surface (the
                             //!< exact measure, surface_distance) after all and were undone
};

//! Up to `iterations` Jacobi rounds over the #V vertices of the closed quad mesh: each vertex
//! moves `step` of the way to the centroid of its edge neighbours, within its tangent plane
//! (normal: the sum of its faces' normals), then onto `surface`, then into `bounds[v]` (#V boxes,
//! an empty box meaning unconstrained). A move that would turn a face whose corners were all good
//! (signed sine >= kBadCornerSine, same side) bad is undone. A round is kept only if the samples'
//! mean distance to the surface (see surface_distance) does not grow; otherwise it is retried
//! with only the vertices of poorly shaped faces relaxed, then half as far, then with the
//! projection alone; if none keeps the distance, smoothing stops. The rounds are judged on fixed
//! candidate faces; at the end, with no_new_intersections, the vertices of faces that intersect
//! where they did not go back (revert_new_intersections); then the result is checked with surface_distance (on every sample,
//! or an even 200k of them) and undone if it is farther. So smoothing never increases the mean
//! distance (nor, with no_new_intersections, adds a self-intersection). Topology is unchanged; deterministic.
SmoothingStats smooth_constrained(Mesh& mesh, const SampleSurface& surface, const std::vector<Box3>& bounds,
                                  const SmoothingOptions& options, Progress* progress = nullptr);

//! Moves every vertex v to `target[v]` (#V positions), except that moves which would turn a good
//! face (all corners' signed sine >= kBadCornerSine) bad, or flip a face's normal, are undone
//! vertex by vertex until none is left. Returns the number of vertices kept at their old place.
int64_t move_without_folding(Mesh& mesh, const std::vector<Vec3>& target);

//! Bounding boxes of each leaf's samples, one per vertex of the first #4T vertices (vertex i
//! belongs to tree.leaves[i]); vertices beyond them (fill-up fallbacks) get the union of their
//! neighbours' boxes.
std::vector<Box3> sample_bounds(const std::vector<Vec3f>& points, const KdTree& tree, const Mesh& mesh);

struct SurfaceDistance {
    double mean = 0.0, max = 0.0;   //!< over the samples, to the nearest triangle
};

//! Distance from each of the #P `samples` to the surface of the quads (each split along its
//! diagonal 0-2, like QuadMesh.triangles()): mean and max. Exact for the `candidates` faces whose
//! centres are nearest to each sample (a tight upper bound in practice).
SurfaceDistance surface_distance(const std::vector<Vec3f>& samples, const Mesh& mesh, int candidates = 24);

//! Every ceil(#samples / most)-th sample (all of them when there are at most `most`, or most is 0).
std::vector<Vec3f> even_subsample(const std::vector<Vec3f>& samples, size_t most);

//! Mean distance from the samples `indices` (into `samples`) to the quads `faces` of `mesh`, each
//! split along its diagonal 0-2; 0 without samples.
double region_distance(const std::vector<Vec3f>& samples, const std::vector<uint32_t>& indices, const Mesh& mesh,
                       const std::vector<int32_t>& faces);

//! Distance from `p` to the triangle a b c.
double point_triangle_distance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

}  // namespace scanquad
