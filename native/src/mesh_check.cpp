#include "mesh_check.h"

#include "union_find.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numeric>

namespace scanquad {
namespace {

struct HalfEdge {
    int32_t lo, hi;      // undirected key
    int64_t corner;      // 4 * face + k: the corner the half-edge leaves from
    bool forward;        // from lo to hi
    bool operator<(const HalfEdge& o) const {
        if (lo != o.lo) return lo < o.lo;
        if (hi != o.hi) return hi < o.hi;
        return corner < o.corner;
    }
};

// The volume of the vertices mapped into the unit box about their bounding box's centre (so that
// no scale over- or underflows), and that box's half extent s: the volume is s^3 times it.
struct UnitVolume {
    double volume = 0.0, half_extent = 0.0;
    double world() const { return volume == 0.0 ? 0.0 : volume * half_extent * half_extent * half_extent; }
};

UnitVolume unit_volume(const Vec3* v, int64_t nv, const Quad* q, int64_t nq) {
    UnitVolume u;
    if (nv == 0) return u;
    Vec3 lo = v[0], hi = v[0];
    for (int64_t i = 1; i < nv; ++i) {
        lo = lo.cwiseMin(v[i]);
        hi = hi.cwiseMax(v[i]);
    }
    const Vec3 centre = 0.5 * lo + 0.5 * hi;
    u.half_extent = (0.5 * hi - 0.5 * lo).maxCoeff();
    if (!(u.half_extent > 0.0)) return u;
    const double inv = 1.0 / u.half_extent;
    auto at = [&](int32_t i) { return Vec3((v[i] - centre) * inv); };
    for (int64_t f = 0; f < nq; ++f) {
        const Vec3 a = at(q[f][0]), b = at(q[f][1]), c = at(q[f][2]), d = at(q[f][3]);
        u.volume += a.dot(b.cross(c)) + a.dot(c.cross(d));
    }
    u.volume /= 6.0;
    return u;
}

}  // namespace

MeshCheck check_mesh(const Vec3* v, int64_t nv, const Quad* q, int64_t nq) {
    MeshCheck r;
    r.vertices = nv;
    r.faces = nq;
    std::vector<uint8_t> used(size_t(nv), 0);
    for (int64_t i = 0; i < nv; ++i) r.nonfinite_vertices += !v[i].allFinite();
    std::vector<HalfEdge> hes;
    hes.reserve(size_t(4 * nq));
    for (int64_t f = 0; f < nq; ++f) {
        bool bad = false;
        for (int k = 0; k < 4; ++k) {
            const int32_t a = q[f][size_t(k)];
            if (a < 0 || a >= nv) bad = true;
            for (int l = k + 1; l < 4; ++l) bad |= (a == q[f][size_t(l)]);
        }
        if (bad) {
            ++r.degenerate_faces;
            continue;
        }
        for (int k = 0; k < 4; ++k) {
            const int32_t a = q[f][size_t(k)], b = q[f][size_t((k + 1) % 4)];
            used[size_t(a)] = 1;
            hes.push_back({std::min(a, b), std::max(a, b), 4 * f + k, a < b});
        }
    }
    std::sort(hes.begin(), hes.end());
    UnionFind<int64_t> corners{size_t(4 * nq)}, parts{size_t(nv)};
    for (size_t s = 0; s < hes.size();) {
        size_t e = s;
        while (e < hes.size() && hes[e].lo == hes[s].lo && hes[e].hi == hes[s].hi) ++e;
        ++r.edges;
        parts.unite(hes[s].lo, hes[s].hi);
        const size_t count = e - s;
        if (count == 1) ++r.boundary_edges;
        if (count > 2) ++r.nonmanifold_edges;
        if (count == 2) {
            if (hes[s].forward == hes[s + 1].forward) ++r.misoriented_edges;
            // The two faces meet at both ends of the edge: join their corners there.
            for (int end = 0; end < 2; ++end) {
                const int32_t vtx = end == 0 ? hes[s].lo : hes[s].hi;
                int64_t c[2];
                for (int side = 0; side < 2; ++side) {
                    const int64_t corner = hes[s + size_t(side)].corner, f = corner / 4;
                    int64_t k = corner % 4;
                    if (q[f][size_t(k)] != vtx) k = (k + 1) % 4;
                    c[side] = 4 * f + k;
                }
                corners.unite(c[0], c[1]);
            }
        }
        s = e;
    }
    // One fan per vertex: all corners at a vertex in one set.
    std::vector<int64_t> fan(size_t(nv), -1);
    std::vector<uint8_t> split(size_t(nv), 0);
    std::vector<int32_t> valence(size_t(nv), 0);
    for (int64_t f = 0; f < nq; ++f) {
        for (int k = 0; k < 4; ++k) {
            const int32_t a = q[f][size_t(k)];
            if (a < 0 || a >= nv) continue;
            ++valence[size_t(a)];
            const int64_t set = corners.find(4 * f + k);
            if (fan[size_t(a)] < 0) fan[size_t(a)] = set;
            else if (fan[size_t(a)] != set) split[size_t(a)] = 1;
        }
    }
    for (int64_t i = 0; i < nv; ++i) {
        r.nonmanifold_vertices += split[size_t(i)];
        r.unused_vertices += !used[size_t(i)];
        if (used[size_t(i)]) ++r.valence[valence[size_t(i)] <= 3 ? 0 : (valence[size_t(i)] == 4 ? 1 : 2)];
    }
    std::vector<uint8_t> root(size_t(nv), 0);
    for (int64_t i = 0; i < nv; ++i)
        if (used[size_t(i)] && !root[size_t(parts.find(i))]) {
            root[size_t(parts.find(i))] = 1;
            ++r.components;
        }
    r.quads_only = r.degenerate_faces == 0;
    r.all_vertices_used = r.unused_vertices == 0;
    r.finite = r.nonfinite_vertices == 0;
    r.watertight = nq > 0 && r.quads_only && r.boundary_edges == 0 && r.nonmanifold_edges == 0;
    r.manifold = r.quads_only && r.nonmanifold_edges == 0 && r.nonmanifold_vertices == 0;
    r.oriented = r.quads_only && r.misoriented_edges == 0 && r.nonmanifold_edges == 0;
    r.euler = (nv - r.unused_vertices) - r.edges + nq;
    UnitVolume unit;
    if (r.quads_only && r.finite) unit = unit_volume(v, nv, q, nq);
    r.signed_volume = unit.world();  // +-inf where the true volume exceeds a float64
    // A closed mesh of a planar cloud encloses no volume: it counts as outward when its volume is
    // zero to rounding (1e-8 of the unit box's volume), and is reported as flat.
    r.flat = r.finite && r.quads_only && std::abs(unit.volume) <= 1e-8;
    r.outward = r.finite && r.watertight && r.oriented && (unit.volume > 0.0 || r.flat);
    if (r.watertight && r.manifold && r.oriented && (2 * r.components - r.euler) % 2 == 0)
        r.genus = (2 * r.components - r.euler) / 2;
    return r;
}

double signed_volume(const Mesh& m) {
    return unit_volume(m.vertices.data(), int64_t(m.vertices.size()), m.quads.data(), int64_t(m.quads.size())).world();
}

bool orient_outward(Mesh& mesh) {
    const UnitVolume unit =
        unit_volume(mesh.vertices.data(), int64_t(mesh.vertices.size()), mesh.quads.data(), int64_t(mesh.quads.size()));
    if (unit.volume >= 0.0) return false;
    for (Quad& q : mesh.quads) std::swap(q[1], q[3]);
    return true;
}

}  // namespace scanquad
