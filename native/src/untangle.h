#pragma once
// Untangling (beyond the paper): the interconnection and the fill-up can leave folded regions,
// connected sets of faces whose normal points against the surface's (a pleat where the mesh
// doubles back; it stays closed and consistently oriented, but is geometrically folded). The
// smoothing cannot undo them, since it refuses moves that flip a face. This stage finds them and
// re-embeds each one with its topology unchanged, fold-free or with fewer folds: the boundary of
// the region stays where it is and the interior vertices take their Tutte (uniform Laplacian)
// positions, then go back onto the samples. Every guarantee of the mesh (closed, manifold, oriented, quads only,
// genus, face count) holds by construction.
#include "knn.h"
#include "orientation.h"
#include "progress.h"
#include "smoothing.h"
#include "types.h"

namespace scanquad {

struct UntangleOptions {
    int reference_neighbors = 8; //!< oriented samples nearest to a face's centre that give its side
    int64_t max_samples = 200000;//!< samples oriented at most (an even subsample of more)
    int threads = 1;             //!< threads of the samples' orientation (0: all cores); same result for any count
    int grow_rings = 1;          //!< rings of faces around a folded component that are re-embedded with it
    int retry_grow_rings = 5;    //!< a rejected region is tried again grown ring by ring, up to this many rings
    int projection_rounds = 3;   //!< rounds of projection of the re-embedded vertices onto the samples
    int relax_rounds = 5;        //!< then rounds of relaxation on the samples (neighbours' centroid, projected)
    double distance_tolerance = 0.05;  //!< the region's samples' mean distance may grow by this fraction
    double max_region_share = 0.25;    //!< regions with more of the mesh's faces than this are left alone
};

struct UntangleStats {
    int64_t folded_before = 0;   //!< faces found folded before the stage
    int64_t folded_after = 0;    //!< and after it
    int64_t regions = 0;         //!< folded regions found (connected, grown)
    int64_t untangled = 0;       //!< re-embeddings kept (each leaves fewer folded faces, so at most folded_before)
    // Why tries were rejected (a region rejected once is tried again, grown, and counts twice):
    int64_t not_disk = 0;        //!< the region was no disk, too large, or had no interior vertex
    int64_t bad_boundary = 0;    //!< (tried anyway) the boundary loop, seen in the region's plane, was not simple and counter-clockwise
    int64_t plane_folded = 0;    //!< (tried anyway) Tutte's embedding folded in the plane (the loop was far from convex)
    int64_t still_folded = 0;    //!< the re-embedded region had no fewer faces disagreeing with their references
    int64_t more_bad = 0;        //!< the region came out with more bad faces
    int64_t farther = 0;         //!< the region's samples came out farther from it
};

//! The unit sum of the `normals` of the `neighbors` oriented points nearest to `p` (`index` holds
//! the points), zero where they cancel: the samples' outward normal about p, up to one sign per
//! piece. `idx` and `d2` are scratch.
Vec3 oriented_normal_at(const NearestNeighbors& index, const std::vector<Vec3>& normals, const Vec3& p, int neighbors,
                        std::vector<uint32_t>& idx, std::vector<double>& d2);

//! Twice the area vector of quad q (the cross product of its diagonals): what the references'
//! turn is weighted by.
inline Vec3 area_normal(const std::vector<Vec3>& v, const Quad& q) {
    return (v[size_t(q[2])] - v[size_t(q[0])]).cross(v[size_t(q[3])] - v[size_t(q[1])]);
}

//! Reference normals of the #F faces of the closed quad mesh, without ground truth: the #N
//! `points` carry consistently oriented `normals` (orientation.h, oriented_normals); a face's
//! reference is the unit sum of the normals of the `neighbors` points nearest to its centre. The
//! samples' orientation has one sign per piece, so all references are turned to the side most
//! faces agree with (area-weighted). Zero where the sum vanishes.
std::vector<Vec3> reference_normals(const Mesh& mesh, const std::vector<Vec3>& points, const std::vector<Vec3>& normals,
                                    int neighbors = 8);
//! The same with the points' `index` built by the caller (for a mesh judged many times); `sign`,
//! if given, receives the turn applied to the samples' normals (1 or -1).
std::vector<Vec3> reference_normals(const Mesh& mesh, const NearestNeighbors& index, const std::vector<Vec3>& normals,
                                    int neighbors = 8, double* sign = nullptr);

//! An even subsample (at most options.max_samples) of the samples of `surface` with their
//! consistently oriented normals (oriented_normals): what folded faces are judged against. It
//! depends on the samples only, so one serves every untangling of a run.
struct OrientedSamples {
    std::vector<Vec3> points, normals;
};
OrientedSamples oriented_samples(const SampleSurface& surface, const UntangleOptions& options = {});

//! Whether quad `q` faces against `reference` (the surface's outward normal there; zero: never).
bool is_folded(const std::vector<Vec3>& vertices, const Quad& q, const Vec3& reference);

//! Faces (#F flags) whose normal (quad_normal) points against their reference normal (is_folded).
std::vector<uint8_t> folded_faces(const Mesh& mesh, const std::vector<Vec3>& reference);

//! Finds the folded faces, groups them into connected regions grown by options.grow_rings rings
//! (holes filled, so each is a disk of faces whose boundary loop is made of good faces' edges) and
//! re-embeds each region's interior vertices: Tutte's embedding (uniform Laplacian) with the
//! boundary loop fixed in 3D, options.projection_rounds projections onto `surface`, then
//! options.relax_rounds rounds of relaxation on it. The reference normals come from the samples'
//! own orientation (oriented_normals, reference_normals). A region's new positions are kept only if
//! fewer of its faces then disagree with their reference normals, the region has no more bad
//! faces (folded or with a corner below kBadCornerSine) than before, and its nearby samples' mean
//! distance to it grows by at most options.distance_tolerance. While faces of the region stay
//! folded (kept or not), it is tried again grown ring by ring from them, up to
//! options.retry_grow_rings. Only vertex positions change. Deterministic for any thread count.
//! Throws InvalidInput for negative options.
UntangleStats untangle(Mesh& mesh, const SampleSurface& surface, const UntangleOptions& options = {},
                       Progress* progress = nullptr);
//! The same with the samples' orientation computed beforehand (oriented_samples of `surface`).
UntangleStats untangle(Mesh& mesh, const SampleSurface& surface, const OrientedSamples& oriented,
                       const UntangleOptions& options = {}, Progress* progress = nullptr);

//! Options of unfold_on_samples.
struct SampleUnfoldOptions {
    int reference_neighbors = 8;  //!< as UntangleOptions::reference_neighbors
    int max_rings = 12;           //!< regions grow from a fold's faces by 2, 3, 4, 6 and 9 rings (each step half again), up to this
    int rounds = 100;             //!< Jacobi rounds of the uniform Laplacian on the samples
    int project_every = 10;       //!< the full projection onto the samples every this many rounds (between: onto the last tangent plane)
    double max_region_share = 0.25;  //!< regions with more of the mesh's faces than this are left alone
    //! A face is opened when the cosine between its normal and its reference is below this: 0, the
    //! folded faces (is_folded); above 0, also faces standing steeply across the surface.
    double steep_cosine = 0.0;
};

struct SampleUnfoldStats {
    int64_t tried = 0;  //!< regions re-embedded
    int64_t kept = 0;   //!< and kept (fewer of their faces folded)
};

//! A second untangling for the folds `untangle` leaves: regions of any topology (an annulus about
//! a torus's inner ring, say), far larger than its disks, relaxed on the samples instead of in a
//! plane. Each connected set of folded faces (against the samples' orientation, as `untangle`
//! judges them; with options.steep_cosine above 0, also faces whose normal makes a smaller cosine
//! with that orientation) that touches a face flagged in `target` (#F flags) is grown by 2, 3, 4,
//! 6, 9 rings from its faces still folded; the region's interior vertices (all of whose faces are
//! in it) take options.rounds Jacobi rounds of the uniform Laplacian (half-way to the neighbours'
//! centroid), each put back onto the samples, with the region's boundary fixed. A region's new
//! positions are kept when fewer of its faces are folded; corners are not judged (the uniform
//! Laplacian pinches quads where the connectivity is irregular), so the caller repairs the
//! result and keeps it only if it comes out better. Only vertex positions change. Deterministic.
//! Throws InvalidInput for negative options or a `target` that is not one flag per face.
SampleUnfoldStats unfold_on_samples(Mesh& mesh, const SampleSurface& surface, const OrientedSamples& oriented,
                                    const std::vector<uint8_t>& target, const SampleUnfoldOptions& options = {},
                                    Progress* progress = nullptr);

}  // namespace scanquad
