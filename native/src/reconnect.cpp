#include "reconnect.h"

#include "self_intersection.h"

#include "corners.h"
#include "edge_rotation.h"
#include "exceptions.h"
#include "knn.h"
#include "mesh_check.h"
#include "singularity.h"
#include "vertex_faces.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <tuple>

namespace scanquad {
namespace {

// Passes of the corner repair after each rotation (up to one ring around the bad quads; the
// repair's default is 12, up to two): the clean clouds and the real scans came out the same with
// 7 as with 12 but for the hippo's detail preset (1 bad quad left against 0), in half the time
// (armadillo, quality preset: the stage 0.69 s -> 0.38 s).
constexpr int kRepairPasses = 7;

// The faces' reference normals (reference_normals) from one index of the oriented samples, and
// the turn they take on the mesh as it stands (`sign`): what a face changed by a try is judged by.
struct References {
    const OrientedSamples& o;
    const NearestNeighbors index;
    int neighbors;
    double sign = 1.0;
    std::vector<uint32_t> idx;
    std::vector<double> d2;

    References(const OrientedSamples& oriented, int k) : o(oriented), index(oriented.points), neighbors(k) {}

    std::vector<Vec3> all(const Mesh& m, double& turn) { return reference_normals(m, index, o.normals, neighbors, &turn); }

    Vec3 of(const Mesh& m, const Quad& q) {
        return sign * oriented_normal_at(index, o.normals, quad_centre(m.vertices, q), neighbors, idx, d2);
    }
};

int64_t count_folded(const Mesh& m, const std::vector<Vec3>& reference) {
    int64_t n = 0;
    for (uint8_t f : folded_faces(m, reference)) n += f;
    return n;
}

// Whether the edge from corner k to k+1 of face f1 may rotate to the hexagon's other diagonal
// `option` (0 or 1), its hexagon going to `h`: not when a vertex would fall below valence 3, the
// hexagon repeats a vertex, or the new edge's ends already share a face.
bool can_rotate(const Mesh& m, const VertexFaces& vf, int32_t f1, int k, int option, EdgeHexagon& h) {
    const auto faces_around = [&](int32_t x) { return std::make_pair(vf.begin(size_t(x)), vf.end(size_t(x))); };
    if (!edge_hexagon(m.quads, f1, k, faces_around, h)) return false;
    const auto valence = [&](int32_t x) { return vf.end(size_t(x)) - vf.begin(size_t(x)); };
    if (valence(h.u) < 4 || valence(h.v) < 4) return false;
    const auto [x, y] = rotated_diagonal(h, option);
    for (const int32_t* g = vf.begin(size_t(x)); g != vf.end(size_t(x)); ++g)
        if (corner_of(m.quads[size_t(*g)], y) >= 0) return false;
    return true;
}

// The samples of `samples` whose distance to the surface a change from `a` to `b` (same faces
// count) may alter: those in the box of the changed faces' corners in both, grown by their mean
// edge length twice.
std::vector<Vec3f> samples_near_change(const std::vector<Vec3f>& samples, const Mesh& a, const Mesh& b) {
    Eigen::AlignedBox3d box;
    double edges = 0.0;
    int64_t count = 0;
    const auto add = [&](const Mesh& m, const Quad& q) {
        for (int k = 0; k < 4; ++k) {
            box.extend(m.vertices[size_t(q[size_t(k)])]);
            edges += (m.vertices[size_t(q[size_t(k)])] - m.vertices[size_t(q[size_t((k + 1) % 4)])]).norm();
            ++count;
        }
    };
    for (size_t f = 0; f < a.quads.size(); ++f) {
        const Quad &p = a.quads[f], &q = b.quads[f];
        bool changed = p != q;
        for (int k = 0; k < 4 && !changed; ++k) changed = a.vertices[size_t(p[size_t(k)])] != b.vertices[size_t(q[size_t(k)])];
        if (changed) add(a, p), add(b, q);
    }
    std::vector<Vec3f> out;
    if (count == 0) return out;
    const double margin = 2.0 * edges / double(count);
    box.min().array() -= margin;
    box.max().array() += margin;
    for (const Vec3f& s : samples)
        if (box.contains(s.cast<double>())) out.push_back(s);
    return out;
}

}  // namespace

ReconnectStats reconnect_bad_quads(Mesh& mesh, const SampleSurface& surface, const OrientedSamples& oriented,
                                   const ReconnectOptions& options, Progress* progress) {
    if (options.rounds < 0) throw InvalidInput("reconnect_bad_quads: rounds must be 0 or more");
    if (options.reference_neighbors < 1) throw InvalidInput("reconnect_bad_quads: reference_neighbors must be at least 1");
    if (!(options.max_distance_growth > -1.0)) throw InvalidInput("reconnect_bad_quads: max_distance_growth must be above -1");
    if (!(options.max_folded_share >= 0.0 && options.max_folded_share <= 1.0))
        throw InvalidInput("reconnect_bad_quads: max_folded_share must be between 0 and 1");
    if (oriented.points.size() != oriented.normals.size())
        throw InvalidInput("reconnect_bad_quads: one oriented normal per oriented sample");
    ReconnectStats stats;
    stats.bad_before = stats.bad_after = count_bad_quads(mesh);
    if (stats.bad_before == 0 || mesh.quads.size() <= 6 || oriented.points.empty()) return stats;
    const MeshCheck check_before = check_mesh(mesh);
    int64_t intersections = options.no_new_intersections ? count_self_intersections(mesh).count : 0;
    References refs(oriented, options.reference_neighbors);
    std::vector<Vec3> reference = refs.all(mesh, refs.sign);
    int64_t folded = stats.folded = count_folded(mesh, reference);
    if (double(folded) > options.max_folded_share * double(mesh.quads.size())) return stats;
    // The samples' mean distance: exact before and after the stage, followed in between through
    // the change each kept rotation makes near it (the whole mesh's is too slow to find per try).
    const bool bounded = std::isfinite(options.max_distance_growth);
    const std::vector<Vec3f> check_samples = bounded ? even_subsample(surface.samples(), 200000) : std::vector<Vec3f>();
    const Mesh input = mesh;
    double mean = stats.mean_before = stats.mean_after = bounded ? surface_distance(check_samples, mesh).mean : 0.0;
    const double max_mean = (1.0 + options.max_distance_growth) * mean;
    struct Try {
        Mesh mesh;
        int64_t bad = 0, folded = 0, deviation = 0;
        bool operator<(const Try& o) const {
            return bad != o.bad ? bad < o.bad : folded != o.folded ? folded < o.folded : deviation < o.deviation;
        }
    };
    for (int round = 0; round < options.rounds && stats.bad_after > 0; ++round) {
        int64_t kept = 0;
        std::vector<int32_t> bad;
        for (size_t f = 0; f < mesh.quads.size(); ++f)
            if (min_corner_sine(mesh.vertices, mesh.quads[f]) < kBadCornerSine) bad.push_back(int32_t(f));
        VertexFaces vf(mesh);  // rebuilt after each kept rotation
        for (size_t i = 0; i < bad.size(); ++i) {
            if (progress) progress->update((double(round) + double(i) / double(bad.size())) / double(options.rounds));
            const int32_t f = bad[i];
            if (!(min_corner_sine(mesh.vertices, mesh.quads[size_t(f)]) < kBadCornerSine)) continue;  // repaired since
            // Each of the quad's edges turned both ways, the corners around the two new quads repaired.
            std::vector<Try> tries;
            for (int k = 0; k < 4; ++k)
                for (int option = 0; option < 2; ++option) {
                    EdgeHexagon h;
                    if (!can_rotate(mesh, vf, f, k, option, h)) continue;
                    ++stats.tried;
                    const int32_t g = h.f2;
                    Try t{mesh};
                    std::tie(t.mesh.quads[size_t(f)], t.mesh.quads[size_t(g)]) = rotated_quads(h, option);
                    std::vector<Vec3> r = reference;
                    r[size_t(f)] = refs.of(t.mesh, t.mesh.quads[size_t(f)]);
                    r[size_t(g)] = refs.of(t.mesh, t.mesh.quads[size_t(g)]);
                    // The two new quads and those sharing a vertex with them (f and g among them).
                    std::vector<uint8_t> near(mesh.quads.size(), 0);
                    for (int32_t e : {f, g})
                        for (int32_t v : t.mesh.quads[size_t(e)])
                            for (const int32_t* n = vf.begin(size_t(v)); n != vf.end(size_t(v)); ++n) near[size_t(*n)] = 1;
                    CornerRepairOptions co;
                    co.only = &near;
                    co.passes = kRepairPasses;
                    t.bad = repair_corners(t.mesh, surface, r, co).bad_after;
                    if (t.bad >= stats.bad_after) continue;
                    t.folded = count_folded(t.mesh, r);
                    if (t.folded > folded) continue;
                    t.deviation = valence_deviation(t.mesh);
                    tries.push_back(std::move(t));
                }
            // The best that passes the whole checks: fresh references, the mesh's guarantees, the samples' distance.
            std::stable_sort(tries.begin(), tries.end());
            for (Try& t : tries) {
                double turn = 1.0;
                std::vector<Vec3> r = refs.all(t.mesh, turn);
                const int64_t now_folded = count_folded(t.mesh, r);
                if (now_folded > folded || !same_topology(check_before, check_mesh(t.mesh))) continue;
                // No more self-intersections (issue 23: refused as folds are).
                const int64_t crossings = options.no_new_intersections ? count_self_intersections(t.mesh).count : 0;
                if (crossings > intersections) continue;
                double change = 0.0;
                if (bounded) {
                    const std::vector<Vec3f> local = samples_near_change(check_samples, mesh, t.mesh);
                    change = (surface_distance(local, t.mesh).mean - surface_distance(local, mesh).mean) *
                             double(local.size()) / double(check_samples.size());
                    if (mean + change > max_mean) continue;
                }
                mean += change;
                intersections = crossings;
                mesh = std::move(t.mesh);
                reference = std::move(r);
                refs.sign = turn;
                stats.bad_after = t.bad;
                folded = now_folded;
                vf = VertexFaces(mesh);
                ++stats.kept;
                ++kept;
                break;
            }
        }
        if (kept == 0) break;
    }
    // A bound the local estimates missed undoes the whole stage.
    if (bounded && stats.kept > 0) {
        stats.mean_after = surface_distance(check_samples, mesh).mean;
        if (stats.mean_after > max_mean) {
            mesh = input;
            stats.bad_after = stats.bad_before;
            stats.mean_after = stats.mean_before;
            stats.kept = 0;
            stats.reverted = true;
        }
    }
    return stats;
}

}  // namespace scanquad
