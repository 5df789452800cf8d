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
// Each face's normal before the turn and its agreement with the face are kept, so a try recomputes
// only the faces it changed; the turn's sum runs over the faces in order, as reference_normals'.
struct References {
    const OrientedSamples& o;
    const NearestNeighbors index;
    int neighbors;
    double sign = 1.0;
    std::vector<Vec3> raw;       //!< per face of the mesh as it stands, before the turn
    std::vector<double> agree;   //!< raw . the face's area normal
    std::vector<uint32_t> idx;
    std::vector<double> d2;

    References(const OrientedSamples& oriented, int k) : o(oriented), index(oriented.points), neighbors(k) {}

    Vec3 unturned(const Mesh& m, const Quad& q) {
        return oriented_normal_at(index, o.normals, quad_centre(m.vertices, q), neighbors, idx, d2);
    }

    Vec3 of(const Mesh& m, const Quad& q) { return sign * unturned(m, q); }

    // The mesh as it stands, every face: the state kept, and the references turned by `sign`.
    std::vector<Vec3> reset(const Mesh& m) {
        raw.resize(m.quads.size());
        agree.resize(m.quads.size());
        for (size_t f = 0; f < m.quads.size(); ++f) {
            raw[f] = unturned(m, m.quads[f]);
            agree[f] = raw[f].dot(area_normal(m.vertices, m.quads[f]));
        }
        return turned(raw, agree, sign);
    }

    // A try `m`: the faces `changed` recomputed from the state kept, the new state in `raw_out`,
    // `agree_out` and `turn`.
    std::vector<Vec3> update(const Mesh& m, const std::vector<int32_t>& changed, std::vector<Vec3>& raw_out,
                             std::vector<double>& agree_out, double& turn) {
        raw_out = raw;
        agree_out = agree;
        for (int32_t f : changed) {
            raw_out[size_t(f)] = unturned(m, m.quads[size_t(f)]);
            agree_out[size_t(f)] = raw_out[size_t(f)].dot(area_normal(m.vertices, m.quads[size_t(f)]));
        }
        return turned(raw_out, agree_out, turn);
    }

    // To the side most faces agree with (area-weighted), as reference_normals turns them.
    static std::vector<Vec3> turned(const std::vector<Vec3>& r, const std::vector<double>& a, double& turn) {
        double agreement = 0.0;
        for (double x : a) agreement += x;
        turn = agreement < 0.0 ? -1.0 : 1.0;
        std::vector<Vec3> out(r.size());
        for (size_t f = 0; f < out.size(); ++f) out[f] = turn < 0.0 ? Vec3(-r[f]) : r[f];
        return out;
    }
};

// The faces of `b` that differ from those of `a` (same face count): another quad, or a corner moved.
std::vector<int32_t> changed_faces(const Mesh& a, const Mesh& b) {
    std::vector<int32_t> out;
    for (size_t f = 0; f < a.quads.size(); ++f) {
        const Quad &p = a.quads[f], &q = b.quads[f];
        bool changed = p != q;
        for (int k = 0; k < 4 && !changed; ++k) changed = a.vertices[size_t(p[size_t(k)])] != b.vertices[size_t(q[size_t(k)])];
        if (changed) out.push_back(int32_t(f));
    }
    return out;
}

// The self-intersecting pairs of `m` with at least one face in `faces` (increasing), each once:
// an index over those faces and the faces whose boxes meet theirs, so a try's count is the mesh's
// less the pairs of the faces it changed, before and after.
int64_t intersections_touching(const Mesh& m, const std::vector<int32_t>& faces) {
    if (faces.empty()) return 0;
    Eigen::AlignedBox3d box;
    for (int32_t f : faces)
        for (int32_t v : m.quads[size_t(f)]) box.extend(m.vertices[size_t(v)]);
    std::vector<int32_t> near;  // global face of each local one
    std::vector<int32_t> corners;
    std::vector<int64_t> offsets{0};
    std::vector<int32_t> local_of_changed;
    size_t next = 0;
    for (size_t f = 0; f < m.quads.size(); ++f) {
        Eigen::AlignedBox3d b;
        for (int32_t v : m.quads[f]) b.extend(m.vertices[size_t(v)]);
        const bool changed = next < faces.size() && faces[next] == int32_t(f);
        if (changed) ++next;
        if (!changed && !b.intersects(box)) continue;
        if (changed) local_of_changed.push_back(int32_t(near.size()));
        near.push_back(int32_t(f));
        corners.insert(corners.end(), m.quads[f].begin(), m.quads[f].end());
        offsets.push_back(int64_t(corners.size()));
    }
    const FaceIntersectionIndex index(m.vertices.data(), int64_t(m.vertices.size()), corners.data(), offsets.data(),
                                      int64_t(near.size()));
    int64_t count = 0;
    std::vector<int32_t> met;
    for (int32_t local : local_of_changed) {
        index.intersecting_faces(local, met);
        const int32_t f = near[size_t(local)];
        for (int32_t other : met) {
            const int32_t g = near[size_t(other)];
            // A pair of two changed faces is counted from its first.
            if (!std::binary_search(faces.begin(), faces.end(), g) || g > f) ++count;
        }
    }
    return count;
}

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
// count; `changed`, changed_faces) may alter: those in the box of the changed faces' corners in
// both, grown by their mean edge length twice.
std::vector<Vec3f> samples_near_change(const std::vector<Vec3f>& samples, const Mesh& a, const Mesh& b,
                                       const std::vector<int32_t>& changed) {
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
    for (int32_t f : changed) add(a, a.quads[size_t(f)]), add(b, b.quads[size_t(f)]);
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
    std::vector<Vec3> reference = refs.reset(mesh);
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
                const std::vector<int32_t> changed = changed_faces(mesh, t.mesh);
                double turn = 1.0;
                std::vector<Vec3> raw;
                std::vector<double> agree;
                std::vector<Vec3> r = refs.update(t.mesh, changed, raw, agree, turn);
                const int64_t now_folded = count_folded(t.mesh, r);
                if (now_folded > folded || !same_topology(check_before, check_mesh(t.mesh))) continue;
                // No more self-intersections (issue 23: refused as folds are).
                const int64_t crossings = options.no_new_intersections
                    ? intersections - intersections_touching(mesh, changed) + intersections_touching(t.mesh, changed)
                    : 0;
                if (crossings > intersections) {
                    ++stats.refused_intersections;
                    continue;
                }
                double change = 0.0;
                if (bounded) {
                    const std::vector<Vec3f> local = samples_near_change(check_samples, mesh, t.mesh, changed);
                    change = (surface_distance(local, t.mesh).mean - surface_distance(local, mesh).mean) *
                             double(local.size()) / double(check_samples.size());
                    if (mean + change > max_mean) continue;
                }
                mean += change;
                intersections = crossings;
                mesh = std::move(t.mesh);
                reference = std::move(r);
                refs.raw = std::move(raw);
                refs.agree = std::move(agree);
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
