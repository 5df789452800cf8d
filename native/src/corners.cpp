#include "corners.h"

#include "exceptions.h"
#include "principal_box.h"
#include "vertex_faces.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

namespace scanquad {
namespace {

constexpr double kPi = 3.14159265358979323846;

bool is_bad(double quality) { return !(quality >= kBadCornerSine); }

// What a move of one vertex is judged by: no more folded quads around it (against their reference
// normals), then fewer bad ones, then a better worst corner.
struct Score {
    int folded = 0, bad = 0;
    double worst = 1.0;
    bool better_than(const Score& o) const {
        if (folded > o.folded) return false;
        return bad < o.bad || (bad == o.bad && (worst > o.worst + 1e-12 || (folded < o.folded && worst >= o.worst)));
    }
};

// The quads' scores; each quad's normal serves both its corners and its side.
Score score_of(const Mesh& m, const int32_t* begin, const int32_t* end, const std::vector<Vec3>& reference) {
    Score s;
    for (const int32_t* f = begin; f != end; ++f) {
        const Quad& q = m.quads[size_t(*f)];
        const Vec3 n = quad_normal(m.vertices, q);
        const double sine = min_corner_sine(m.vertices, q, n);
        s.bad += is_bad(sine);
        s.worst = std::min(s.worst, sine);
        s.folded += n.dot(reference[size_t(*f)]) < 0.0;
    }
    return s;
}

// The quads sharing a vertex with a quad around v, each once: what the samples near v lie on.
std::vector<int32_t> quads_near(const Mesh& m, const VertexFaces& vf, size_t v) {
    std::vector<int32_t> out;
    for (const int32_t* f = vf.begin(v); f != vf.end(v); ++f)
        for (int32_t u : m.quads[size_t(*f)]) out.insert(out.end(), vf.begin(size_t(u)), vf.end(size_t(u)));
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
    return out;
}

// Where a vertex was before the stage and what bounds its moves: its 2k nearest samples there,
// their radius, how far from a sample it may end, the box it may end in, and (found when first
// needed) the samples' allowed mean distance to the quads near it. Depends on the mesh before the
// stage only, so it is found once per vertex.
struct Anchor {
    std::vector<uint32_t> near;
    std::vector<int32_t> faces;
    double radius = 0.0, gap = 0.0, limit = -1.0;
    // The box of those samples and of the place before, in the samples' principal frame about their
    // centroid, grown by a tenth of its size: across a part thinner than the samples' reach (a
    // needle 1000:1:1) the local fit's projection may land well off the part (3.5 radii, measured).
    PrincipalBox box;
};

Anchor anchor_of(const Mesh& original, size_t v, const SampleSurface& surface) {
    Anchor a;
    const Vec3& before = original.vertices[v];
    surface.nearest(before, 2 * surface.k(), a.near);
    for (uint32_t i : a.near) a.radius = std::max(a.radius, (surface.samples()[i].cast<double>() - before).norm());
    a.gap = std::max(surface.nearest_distance(before), 0.25 * a.radius);
    a.box = principal_box(int64_t(a.near.size()),
                          [&](int64_t i) -> Vec3 { return surface.samples()[a.near[size_t(i)]].cast<double>(); });
    a.box.extend(before);
    a.box.grow(0.1, 1e-3 * a.radius);
    return a;
}

// Tries to move vertex v (along its tangent plane, then onto the scan); true if it moved. The
// mesh's vertex v is used as scratch while searching.
constexpr std::ptrdiff_t kMostRepairValence = 64;

bool repair_vertex(Mesh& m, const Mesh& original, const VertexFaces& vf, size_t v, const SampleSurface& surface,
                   const std::vector<Vec3>& reference, const CornerRepairOptions& o,
                   std::unordered_map<size_t, Anchor>& anchors) {
    // A vertex of a fan this wide (a fill-up on degenerate input) is left: each try would cost
    // its whole fan, and no position mends so many corners at once.
    if (vf.end(v) - vf.begin(v) > kMostRepairValence) return false;
    const Vec3 origin = m.vertices[v];
    Vec3 normal = Vec3::Zero();
    double length = 0.0;
    int edges = 0;
    for (const int32_t* f = vf.begin(v); f != vf.end(v); ++f) {
        const Quad& q = m.quads[size_t(*f)];
        const Vec3 r = reference[size_t(*f)];
        normal += r.isZero() ? quad_normal(m.vertices, q) : r;
        for (int k = 0; k < 4; ++k)
            if (size_t(q[size_t(k)]) == v) {
                length += (m.vertices[size_t(q[size_t((k + 1) % 4)])] - origin).norm();
                ++edges;
            }
    }
    if (edges == 0 || !(normal.norm() > 0.0) || !(length > 0.0)) return false;
    normal.normalize();
    length /= edges;
    // The tangent plane's frame, and the search directions in it.
    const Vec3 seed = std::abs(normal.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
    const Vec3 t1 = normal.cross(seed).normalized(), t2 = normal.cross(t1);
    std::vector<Vec3> dirs(size_t(o.directions));
    for (int i = 0; i < o.directions; ++i) {
        const double a = 2.0 * kPi * i / o.directions;
        dirs[size_t(i)] = std::cos(a) * t1 + std::sin(a) * t2;
    }
    const auto score = [&](const Vec3& p) {
        m.vertices[v] = p;
        const Score s = score_of(m, vf.begin(v), vf.end(v), reference);
        m.vertices[v] = origin;
        return s;
    };
    // It stays within options.max_move edges of where it was before the stage and within its
    // anchor's radius; at the end, near a sample and with its samples' distance bounded.
    const Vec3& before = original.vertices[v];
    auto found = anchors.find(v);
    if (found == anchors.end()) found = anchors.emplace(v, anchor_of(original, v, surface)).first;
    Anchor& a = found->second;
    const double reach = std::min(o.max_move * length, a.radius), reach2 = reach * reach;
    // Nor does it leave, in its tangent plane, the box of the other corners of its quads: no spikes
    // where the samples' local fit is poor (thin parts, where the k nearest samples span the
    // part's width).
    Eigen::AlignedBox2d hull;
    const auto tangent = [&](const Vec3& p) { return Eigen::Vector2d((p - origin).dot(t1), (p - origin).dot(t2)); };
    for (const int32_t* f = vf.begin(v); f != vf.end(v); ++f)
        for (int32_t u : m.quads[size_t(*f)])
            if (size_t(u) != v) hull.extend(tangent(m.vertices[size_t(u)]));
    const Score start = score(origin);
    Score best = start;
    Vec3 at = origin;
    // Far starting places, in the tangent plane within reach: for each quad around v the corner that
    // makes it a parallelogram, then the centroid of v's neighbours along edges.
    const auto try_start = [&](const Vec3& c) {
        Vec3 d = c - origin;
        d -= d.dot(normal) * normal;
        if ((origin + d - before).squaredNorm() > reach2) return;
        const Score s = score(origin + d);
        if (s.better_than(best)) {
            best = s;
            at = origin + d;
        }
    };
    Vec3 centroid = Vec3::Zero();
    for (const int32_t* f = vf.begin(v); f != vf.end(v); ++f) {
        const Quad& q = m.quads[size_t(*f)];
        int k = 0;
        while (size_t(q[size_t(k)]) != v) ++k;
        const Vec3& next = m.vertices[size_t(q[size_t((k + 1) % 4)])];
        try_start(next + m.vertices[size_t(q[size_t((k + 3) % 4)])] - m.vertices[size_t(q[size_t((k + 2) % 4)])]);
        centroid += next;
    }
    try_start(centroid / double(edges));
    // Then a pattern search from the best of them.
    for (double step = o.first_step * length; step >= o.first_step * length / 64.0; step *= 0.5) {
        for (int moves = 0; moves < 8; ++moves) {
            Score round = best;
            Vec3 next = at;
            for (const Vec3& d : dirs) {
                const Vec3 p = at + step * d;
                if ((p - before).squaredNorm() > reach2) continue;
                const Score s = score(p);
                if (s.better_than(round)) {
                    round = s;
                    next = p;
                }
            }
            if (!round.better_than(best)) break;
            best = round;
            at = next;
        }
    }
    if (at == origin) return false;
    if (a.limit < 0.0) {
        a.faces = quads_near(original, vf, v);
        a.limit = o.distance_tolerance * region_distance(surface.samples(), a.near, original, a.faces) + 1e-12;
    }
    // Onto the scan; if that spoils the gain or strays from the samples, a shorter move is tried.
    for (int shorten = 0; shorten < 4; ++shorten, at = 0.5 * (at + origin)) {
        Vec3 on = at;
        surface.project(at, on);
        const bool inside = (on - before).squaredNorm() <= reach2 && hull.contains(tangent(on)) &&
                            a.box.contains(on) &&
                            surface.nearest_distance(on) <= a.gap;
        if (!inside || !score(on).better_than(start)) continue;
        m.vertices[v] = on;
        if (region_distance(surface.samples(), a.near, m, a.faces) <= a.limit) return true;
        m.vertices[v] = origin;
    }
    return false;
}

}  // namespace

CornerRepairStats repair_corners(Mesh& mesh, const SampleSurface& surface, const std::vector<Vec3>& reference,
                                 const CornerRepairOptions& o, Progress* progress) {
    if (reference.size() != mesh.quads.size()) throw InvalidInput("repair_corners: one reference normal per face");
    if (o.passes < 0) throw InvalidInput("repair_corners: passes must be 0 or more");
    if (o.directions < 3) throw InvalidInput("repair_corners: directions must be at least 3");
    if (!(o.first_step > 0.0) || !(o.max_move > 0.0)) throw InvalidInput("repair_corners: steps must be positive");
    if (!(o.distance_tolerance >= 1.0)) throw InvalidInput("repair_corners: distance_tolerance must be 1 or more");
    if (o.only && o.only->size() != mesh.quads.size()) throw InvalidInput("repair_corners: one flag per face in only");
    CornerRepairStats stats;
    const size_t nf = mesh.quads.size(), nv = mesh.vertices.size();
    // The bad quads (with options.only, those flagged there unless `everywhere`).
    const auto bad_faces = [&](bool everywhere) {
        std::vector<uint8_t> bad(nf, 0);
        for (size_t f = 0; f < nf; ++f)
            bad[f] = (everywhere || !o.only || (*o.only)[f]) && is_bad(min_corner_sine(mesh.vertices, mesh.quads[f]));
        return bad;
    };
    for (uint8_t b : bad_faces(true)) stats.bad_before += b;
    std::vector<uint8_t> bad = bad_faces(false);
    const VertexFaces vf(mesh);
    const Mesh original = mesh;
    std::unordered_map<size_t, Anchor> anchors;
    std::vector<uint8_t> visit(nv), face_mark(nf);
    for (int pass = 0; pass < o.passes; ++pass) {
        if (std::find(bad.begin(), bad.end(), uint8_t(1)) == bad.end()) break;
        ++stats.passes;
        // The bad quads grown by rings of quads sharing a vertex: 0 rings for passes 0-2, 1 for 3-6, 2 after.
        const int rings = pass < 3 ? 0 : pass < 7 ? 1 : 2;
        face_mark = bad;
        for (int r = 0; r < rings; ++r) {
            std::vector<uint8_t> grown = face_mark;
            for (size_t f = 0; f < nf; ++f)
                if (face_mark[f])
                    for (int32_t v : mesh.quads[f])
                        for (const int32_t* g = vf.begin(size_t(v)); g != vf.end(size_t(v)); ++g) grown[size_t(*g)] = 1;
            face_mark.swap(grown);
        }
        std::fill(visit.begin(), visit.end(), uint8_t(0));
        for (size_t f = 0; f < nf; ++f)
            if (face_mark[f])
                for (int32_t v : mesh.quads[f]) visit[size_t(v)] = 1;
        int64_t moved = 0;
        for (size_t v = 0; v < nv; ++v) {
            if (visit[v] && repair_vertex(mesh, original, vf, v, surface, reference, o, anchors)) ++moved;
            if (progress && v % 4096 == 0) progress->update((pass + double(v) / double(nv)) / o.passes);
        }
        stats.moves += moved;
        bad = bad_faces(false);
        if (moved == 0 && rings == 2) break;
    }
    for (uint8_t b : o.only ? bad_faces(true) : bad) stats.bad_after += b;
    return stats;
}

}  // namespace scanquad
