#include "untangle.h"

#include "exceptions.h"
#include "knn.h"
#include "vertex_faces.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <iterator>
#include <stdexcept>

namespace scanquad {
namespace {

// The faces around each vertex and the face across each edge of each quad (edge k runs from
// corner k to corner k+1; -1 where the mesh is open or non-manifold there).
struct FaceTopology {
    VertexFaces around;
    std::vector<std::array<int32_t, 4>> across;

    explicit FaceTopology(const Mesh& m) : around(m) {
        const size_t nf = m.quads.size();
        across.assign(nf, {-1, -1, -1, -1});
        for (size_t f = 0; f < nf; ++f)
            for (int k = 0; k < 4; ++k) {
                const int32_t a = m.quads[f][size_t(k)], b = m.quads[f][size_t((k + 1) % 4)];
                for (const int32_t* g = around.begin(size_t(b)); g != around.end(size_t(b)); ++g) {
                    if (size_t(*g) == f) continue;
                    const Quad& o = m.quads[size_t(*g)];
                    for (int l = 0; l < 4; ++l)
                        if (o[size_t(l)] == b && o[size_t((l + 1) % 4)] == a) across[f][size_t(k)] = *g;
                }
            }
    }
};

// `set` (sorted face indices) grown by `rings` rings of faces sharing a vertex; sorted.
std::vector<int32_t> grow(const Mesh& m, const FaceTopology& t, std::vector<int32_t> set, int rings,
                          std::vector<uint8_t>& mark) {
    for (int32_t f : set) mark[size_t(f)] = 1;
    std::vector<int32_t> frontier = set;
    for (int r = 0; r < rings && !frontier.empty(); ++r) {
        std::vector<int32_t> next;
        for (int32_t f : frontier)
            for (int32_t v : m.quads[size_t(f)])
                for (const int32_t* g = t.around.begin(size_t(v)); g != t.around.end(size_t(v)); ++g)
                    if (!mark[size_t(*g)]) mark[size_t(*g)] = 1, next.push_back(*g), set.push_back(*g);
        frontier.swap(next);
    }
    for (int32_t f : set) mark[size_t(f)] = 0;
    std::sort(set.begin(), set.end());
    return set;
}

// The `folded` faces (#F flags) grown by `rings` rings, split into the pieces connected across
// edges; each piece sorted, the pieces in the order of their smallest face.
std::vector<std::vector<int32_t>> folded_components(const Mesh& m, const FaceTopology& t, const std::vector<uint8_t>& folded,
                                                    int rings, std::vector<uint8_t>& mark) {
    const size_t nf = m.quads.size();
    std::vector<int32_t> seeds;
    for (size_t f = 0; f < nf; ++f)
        if (folded[f]) seeds.push_back(int32_t(f));
    const std::vector<int32_t> grown = grow(m, t, seeds, rings, mark);
    std::vector<uint8_t> in_grown(nf, 0), done(nf, 0);
    for (int32_t f : grown) in_grown[size_t(f)] = 1;
    std::vector<std::vector<int32_t>> components;
    for (int32_t f : grown) {
        if (done[size_t(f)]) continue;
        std::vector<int32_t> comp{f}, stack{f};
        done[size_t(f)] = 1;
        while (!stack.empty()) {
            const int32_t h = stack.back();
            stack.pop_back();
            for (int32_t g : t.across[size_t(h)])
                if (g >= 0 && in_grown[size_t(g)] && !done[size_t(g)]) done[size_t(g)] = 1, comp.push_back(g), stack.push_back(g);
        }
        std::sort(comp.begin(), comp.end());
        components.push_back(std::move(comp));
    }
    return components;
}

// A region of faces, a disk: its faces (sorted), its interior vertices and its boundary loop.
struct Region {
    std::vector<int32_t> faces, interior, loop;
};

// Fills the holes of `faces` (pieces of the rest of the mesh, reached across edges, that stay
// smaller than the region's size times 4 plus 16 faces) and checks that the result is a disk
// whose boundary is one simple loop. Returns false when it is not.
bool make_disk(const Mesh& m, const FaceTopology& t, std::vector<int32_t> faces, std::vector<uint8_t>& mark,
               Region& out) {
    const size_t nf = m.quads.size();
    for (int32_t f : faces) mark[size_t(f)] = 1;
    const size_t limit = 4 * faces.size() + 16;
    std::vector<int32_t> added, piece, stack;
    // Flood the rest of the mesh from every face next to the region (mark 2: this flood, 3: known
    // to reach the outside, 1: the region and its holes).
    const size_t base = faces.size();
    std::vector<int32_t> visited;
    for (size_t i = 0; i < base; ++i)
        for (int32_t g : t.across[size_t(faces[i])]) {
            if (g < 0 || mark[size_t(g)]) continue;
            piece.assign(1, g);
            stack.assign(1, g);
            mark[size_t(g)] = 2;
            bool outside = false;
            while (!stack.empty() && !outside) {
                const int32_t h = stack.back();
                stack.pop_back();
                for (int32_t n : t.across[size_t(h)]) {
                    if (n < 0 || mark[size_t(n)] == 3) { outside = true; break; }
                    if (mark[size_t(n)]) continue;
                    mark[size_t(n)] = 2;
                    piece.push_back(n);
                    stack.push_back(n);
                    if (piece.size() > limit) { outside = true; break; }
                }
            }
            if (outside) {
                for (int32_t h : piece) mark[size_t(h)] = 3, visited.push_back(h);  // known to be outside
            } else {
                for (int32_t h : piece) mark[size_t(h)] = 1, added.push_back(h);
            }
        }
    faces.insert(faces.end(), added.begin(), added.end());
    for (int32_t h : visited) mark[size_t(h)] = 0;
    std::sort(faces.begin(), faces.end());
    // Boundary: directed edges of region faces whose twin face is outside; one simple loop.
    std::vector<std::pair<int32_t, int32_t>> boundary;
    bool ok = faces.size() < nf;
    for (int32_t f : faces)
        for (int k = 0; k < 4 && ok; ++k) {
            const int32_t g = t.across[size_t(f)][size_t(k)];
            if (g < 0) ok = false;
            else if (mark[size_t(g)] != 1)
                boundary.emplace_back(m.quads[size_t(f)][size_t(k)], m.quads[size_t(f)][size_t((k + 1) % 4)]);
        }
    for (int32_t f : faces) mark[size_t(f)] = 0;
    if (!ok || boundary.size() < 3) return false;
    std::sort(boundary.begin(), boundary.end());
    for (size_t i = 1; i < boundary.size(); ++i)
        if (boundary[i].first == boundary[i - 1].first) return false;  // a pinched boundary vertex
    // Follow the loop from its first edge: it must visit every boundary edge.
    size_t steps = 0;
    int32_t v = boundary[0].second;
    out.loop.assign(1, boundary[0].first);
    while (v != boundary[0].first && steps <= boundary.size()) {
        auto it = std::lower_bound(boundary.begin(), boundary.end(), std::make_pair(v, INT32_MIN));
        if (it == boundary.end() || it->first != v) return false;
        out.loop.push_back(v);
        v = it->second;
        ++steps;
    }
    if (steps + 1 != boundary.size()) return false;
    // A disk: V - E + F = 1.
    std::vector<int32_t> verts;
    std::vector<std::pair<int32_t, int32_t>> edges;
    for (int32_t f : faces) {
        const Quad& q = m.quads[size_t(f)];
        for (int k = 0; k < 4; ++k) {
            verts.push_back(q[size_t(k)]);
            const int32_t a = q[size_t(k)], b = q[size_t((k + 1) % 4)];
            edges.emplace_back(std::min(a, b), std::max(a, b));
        }
    }
    std::sort(verts.begin(), verts.end());
    verts.erase(std::unique(verts.begin(), verts.end()), verts.end());
    std::sort(edges.begin(), edges.end());
    edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
    if (int64_t(verts.size()) - int64_t(edges.size()) + int64_t(faces.size()) != 1) return false;
    out.faces = std::move(faces);
    out.interior.clear();
    for (int32_t u : verts)
        if (!std::binary_search(boundary.begin(), boundary.end(), std::make_pair(u, INT32_MIN),
                                [](const auto& a, const auto& b) { return a.first < b.first; }))
            out.interior.push_back(u);
    return !out.interior.empty();
}

bool bad_face(const std::vector<Vec3>& v, const Quad& q, const Vec3& reference) {
    const Vec3 n = quad_normal(v, q);
    return n.isZero() || (!reference.isZero() && n.dot(reference) < 0.0) || min_corner_sine(v, q) < kBadCornerSine;
}


// Re-embeds the region's interior vertices; keeps them only if the region comes out better.
bool reembed(Mesh& m, const Region& r, const SampleSurface& surface, const std::vector<Vec3>& reference,
             const UntangleOptions& o, std::vector<int32_t>& local, UntangleStats& stats) {
    // The plane of the region (least-variance direction of its vertices, turned like the faces'
    // references). Tutte's embedding is fold-free in it when the projected boundary loop is convex;
    // a loop that is not even simple and counter-clockwise is counted (the check on the samples
    // below decides).
    Vec3 mean = Vec3::Zero(), up = Vec3::Zero();
    for (int32_t v : r.loop) mean += m.vertices[size_t(v)];
    for (int32_t v : r.interior) mean += m.vertices[size_t(v)];
    mean /= double(r.loop.size() + r.interior.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const auto* list : {&r.loop, &r.interior})
        for (int32_t v : *list) cov += (m.vertices[size_t(v)] - mean) * (m.vertices[size_t(v)] - mean).transpose();
    for (int32_t f : r.faces) up += reference[size_t(f)];
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    if (eig.info() != Eigen::Success) return ++stats.bad_boundary, false;
    Vec3 normal = eig.eigenvectors().col(0);
    if (normal.dot(up) < 0.0) normal = -normal;
    const Vec3 t1 = eig.eigenvectors().col(2), t2 = normal.cross(t1);
    auto flat = [&](const Vec3& p) { return Eigen::Vector2d((p - mean).dot(t1), (p - mean).dot(t2)); };
    auto cross2 = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); };
    {
        const size_t nb = r.loop.size();
        std::vector<Eigen::Vector2d> b(nb);
        for (size_t i = 0; i < nb; ++i) b[i] = flat(m.vertices[size_t(r.loop[i])]);
        double area = 0.0;
        for (size_t i = 0; i < nb; ++i) area += cross2(b[i], b[(i + 1) % nb]);
        bool simple = area > 0.0;
        for (size_t i = 0; i < nb && simple; ++i)
            for (size_t j = i + 2; j < nb && simple; ++j) {
                if (i == 0 && j == nb - 1) continue;  // neighbours through the loop's start
                const Eigen::Vector2d &p = b[i], &p2 = b[(i + 1) % nb], &q = b[j], &q2 = b[(j + 1) % nb];
                const double d1 = cross2(p2 - p, q - p), d2 = cross2(p2 - p, q2 - p);
                const double d3 = cross2(q2 - q, p - q), d4 = cross2(q2 - q, p2 - q);
                if (((d1 > 0) != (d2 > 0)) && ((d3 > 0) != (d4 > 0))) simple = false;
            }
        if (!simple) ++stats.bad_boundary;
    }
    const size_t ni = r.interior.size();
    for (size_t i = 0; i < ni; ++i) local[size_t(r.interior[i])] = int32_t(i);
    std::vector<std::pair<int32_t, int32_t>> edges;
    for (int32_t f : r.faces) {
        const Quad& q = m.quads[size_t(f)];
        for (int k = 0; k < 4; ++k) {
            const int32_t a = q[size_t(k)], b = q[size_t((k + 1) % 4)];
            edges.emplace_back(std::min(a, b), std::max(a, b));
        }
    }
    std::sort(edges.begin(), edges.end());
    edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
    // Uniform Laplacian of the interior with the boundary fixed at its place in 3D: tangentially
    // this is Tutte's embedding of the boundary projected onto any plane, normally a membrane.
    std::vector<Eigen::Triplet<double>> triplets;
    Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(Eigen::Index(ni), 3);
    auto side = [&](int32_t a, int32_t b) {
        const int32_t i = local[size_t(a)];
        if (i < 0) return;
        triplets.emplace_back(i, i, 1.0);
        const int32_t j = local[size_t(b)];
        if (j >= 0) triplets.emplace_back(i, j, -1.0);
        else rhs.row(i) += m.vertices[size_t(b)].transpose();
    };
    for (const auto& [a, b] : edges) side(a, b), side(b, a);
    const Eigen::Index n = Eigen::Index(ni);
    Eigen::SparseMatrix<double> lap(n, n);
    lap.setFromTriplets(triplets.begin(), triplets.end());
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(lap);
    bool solved = solver.info() == Eigen::Success;
    Eigen::MatrixXd x;
    if (solved) {
        x = solver.solve(rhs);
        solved = solver.info() == Eigen::Success && x.allFinite();
    }
    if (!solved) {
        for (int32_t v : r.interior) local[size_t(v)] = -1;
        return ++stats.not_disk, false;
    }

    const std::vector<Vec3> old = m.vertices;
    for (size_t i = 0; i < ni; ++i) m.vertices[size_t(r.interior[i])] = x.row(Eigen::Index(i)).transpose();
    // Tutte's embedding seen in the plane: convex, counter-clockwise faces when the loop is convex.
    // Counted only: a curved region may still come out fold-free once on the samples.
    bool plane_folded = false;
    for (int32_t f : r.faces) {
        const Quad& q = m.quads[size_t(f)];
        for (int k = 0; k < 4; ++k) {
            const Eigen::Vector2d a = flat(m.vertices[size_t(q[size_t(k)])]);
            plane_folded |= !(cross2(flat(m.vertices[size_t(q[size_t((k + 1) % 4)])]) - a,
                                     flat(m.vertices[size_t(q[size_t((k + 3) % 4)])]) - a) > 0.0);
        }
    }
    stats.plane_folded += plane_folded;
    int64_t old_bad = 0;
    for (int32_t f : r.faces) old_bad += bad_face(old, m.quads[size_t(f)], reference[size_t(f)]);
    std::vector<uint32_t> near, idx;
    for (int32_t f : r.faces) {
        surface.nearest(quad_centre(old, m.quads[size_t(f)]), 6, idx);
        near.insert(near.end(), idx.begin(), idx.end());
    }
    auto onto_samples = [&](Vec3 p, int rounds) {
        for (int round = 0; round < rounds; ++round) {
            Vec3 q;
            if (!surface.project(p, q) || !q.allFinite()) break;
            p = q;
        }
        return p;
    };
    for (size_t i = 0; i < ni; ++i) m.vertices[size_t(r.interior[i])] = onto_samples(x.row(Eigen::Index(i)).transpose(), o.projection_rounds);
    // Relaxed on the samples: each interior vertex to its neighbours' centroid, then onto the samples.
    if (o.relax_rounds > 0) {
        std::vector<std::vector<int32_t>> nbrs(ni);
        for (const auto& [a, b] : edges) {
            if (local[size_t(a)] >= 0) nbrs[size_t(local[size_t(a)])].push_back(b);
            if (local[size_t(b)] >= 0) nbrs[size_t(local[size_t(b)])].push_back(a);
        }
        std::vector<Vec3> next(ni);
        for (int round = 0; round < o.relax_rounds; ++round) {
            for (size_t i = 0; i < ni; ++i) {
                Vec3 c = Vec3::Zero();
                for (int32_t j : nbrs[i]) c += m.vertices[size_t(j)];
                next[i] = onto_samples(c / double(std::max<size_t>(1, nbrs[i].size())), 1);
            }
            for (size_t i = 0; i < ni; ++i) m.vertices[size_t(r.interior[i])] = next[i];
        }
    }
    for (int32_t v : r.interior) local[size_t(v)] = -1;
    // A partial unfolding is kept too (fewer folded faces, no more bad ones, the distance bounded):
    // the faces still folded are tried again, grown. Measured on clean tori, mugs and double tori
    // (seeds 0-9, 2000 and 4000 faces): 18% fewer folded quads (2421 to 1990) than keeping
    // complete unfoldings only.
    const auto folded_at = [&](const std::vector<Vec3>& positions, int32_t f) {
        const Vec3 n = quad_normal(positions, m.quads[size_t(f)]);
        return n.isZero() || (!reference[size_t(f)].isZero() && !(n.dot(reference[size_t(f)]) > 0.0));
    };
    int64_t old_folded = 0, new_folded = 0, new_bad = 0;
    for (int32_t f : r.faces) {
        old_folded += folded_at(old, f);
        new_folded += folded_at(m.vertices, f);
        new_bad += bad_face(m.vertices, m.quads[size_t(f)], reference[size_t(f)]);
    }
    bool ok = new_folded < old_folded;
    if (!ok) ++stats.still_folded;
    if (ok && new_bad > old_bad) ok = false, ++stats.more_bad;
    if (ok) {
        for (int32_t f : r.faces) {
            surface.nearest(quad_centre(m.vertices, m.quads[size_t(f)]), 6, idx);
            near.insert(near.end(), idx.begin(), idx.end());
        }
        std::sort(near.begin(), near.end());
        near.erase(std::unique(near.begin(), near.end()), near.end());
        Mesh before{old, {}};
        before.quads.swap(m.quads);
        const double d_old = region_distance(surface.samples(), near, before, r.faces);
        m.quads.swap(before.quads);
        const double d_new = region_distance(surface.samples(), near, m, r.faces);
        ok = d_new <= d_old * (1.0 + o.distance_tolerance);
        stats.farther += !ok;
    }
    if (!ok) m.vertices = old;
    return ok;
}

// Whether quad q's normal makes a cosine below `cosine` with its (unit) reference; never for a
// zero normal or reference. At 0, is_folded.
bool is_steep(const std::vector<Vec3>& v, const Quad& q, const Vec3& reference, double cosine) {
    const Vec3 n = quad_normal(v, q);
    return !n.isZero() && !reference.isZero() && n.dot(reference) < cosine;
}

// The interior vertices of `region` (sorted faces; vertices all of whose faces are in it) relaxed
// on the samples with the region's boundary fixed; kept if fewer of its faces are folded (steeper
// than o.steep_cosine).
bool relax_on_samples(Mesh& m, const FaceTopology& t, const SampleSurface& surface, const std::vector<Vec3>& reference,
                      const std::vector<int32_t>& region, const SampleUnfoldOptions& o, std::vector<uint8_t>& in_region) {
    for (int32_t f : region) in_region[size_t(f)] = 1;
    std::vector<int32_t> interior;
    for (int32_t f : region)
        for (int32_t v : m.quads[size_t(f)]) {
            bool inside = true;
            for (const int32_t* g = t.around.begin(size_t(v)); g != t.around.end(size_t(v)) && inside; ++g)
                inside = in_region[size_t(*g)];
            if (inside) interior.push_back(v);
        }
    for (int32_t f : region) in_region[size_t(f)] = 0;
    std::sort(interior.begin(), interior.end());
    interior.erase(std::unique(interior.begin(), interior.end()), interior.end());
    if (interior.empty()) return false;
    std::vector<std::vector<int32_t>> nbrs(interior.size());  // edge neighbours
    for (size_t i = 0; i < interior.size(); ++i) {
        const int32_t v = interior[i];
        for (const int32_t* g = t.around.begin(size_t(v)); g != t.around.end(size_t(v)); ++g) {
            const Quad& q = m.quads[size_t(*g)];
            for (int k = 0; k < 4; ++k)
                if (q[size_t(k)] == v) nbrs[i].push_back(q[size_t((k + 1) % 4)]), nbrs[i].push_back(q[size_t((k + 3) % 4)]);
        }
        std::sort(nbrs[i].begin(), nbrs[i].end());
        nbrs[i].erase(std::unique(nbrs[i].begin(), nbrs[i].end()), nbrs[i].end());
    }
    std::vector<Vec3> old(interior.size()), next(interior.size()), plane_point(interior.size()),
        plane_normal(interior.size(), Vec3::Zero());
    for (size_t i = 0; i < interior.size(); ++i) old[i] = m.vertices[size_t(interior[i])];
    const int every = std::max(1, o.project_every);
    for (int round = 0; round < o.rounds; ++round) {
        // The full projection (a local fit of the samples) is the cost: between its rounds each
        // vertex goes onto the tangent plane it last got.
        const bool full = round == 0 || round % every == every - 1 || round == o.rounds - 1;
        for (size_t i = 0; i < interior.size(); ++i) {
            Vec3 c = Vec3::Zero();
            for (int32_t j : nbrs[i]) c += m.vertices[size_t(j)];
            const Vec3 p = 0.5 * (m.vertices[size_t(interior[i])] + c / double(nbrs[i].size()));
            if (full) {
                Vec3 q, n;
                const bool on = surface.project(p, q, &n) && q.allFinite() && n.allFinite();
                next[i] = on ? q : p;
                plane_point[i] = next[i];
                plane_normal[i] = on ? n : Vec3::Zero();
            } else {
                next[i] = p - (p - plane_point[i]).dot(plane_normal[i]) * plane_normal[i];
            }
        }
        for (size_t i = 0; i < interior.size(); ++i) m.vertices[size_t(interior[i])] = next[i];
    }
    int64_t folded_then = 0, folded_now = 0;
    for (int32_t f : region) folded_now += is_steep(m.vertices, m.quads[size_t(f)], reference[size_t(f)], o.steep_cosine);
    for (size_t i = 0; i < interior.size(); ++i) std::swap(m.vertices[size_t(interior[i])], old[i]);
    for (int32_t f : region) folded_then += is_steep(m.vertices, m.quads[size_t(f)], reference[size_t(f)], o.steep_cosine);
    if (folded_now >= folded_then) return false;
    for (size_t i = 0; i < interior.size(); ++i) m.vertices[size_t(interior[i])] = old[i];
    return true;
}

}  // namespace

Vec3 oriented_normal_at(const NearestNeighbors& index, const std::vector<Vec3>& normals, const Vec3& p, int neighbors,
                        std::vector<uint32_t>& idx, std::vector<double>& d2) {
    index.knn(p, neighbors, idx, d2);
    Vec3 sum = Vec3::Zero();
    for (uint32_t i : idx) sum += normals[i];
    const double len = sum.norm();
    return len > 0.0 && std::isfinite(len) ? Vec3(sum / len) : Vec3::Zero();
}

std::vector<Vec3> reference_normals(const Mesh& mesh, const std::vector<Vec3>& points, const std::vector<Vec3>& normals,
                                    int neighbors) {
    if (neighbors < 1) throw InvalidInput("reference_normals: neighbors must be at least 1");
    if (points.size() != normals.size()) throw InvalidInput("reference_normals: one normal per point");
    if (points.empty()) return std::vector<Vec3>(mesh.quads.size(), Vec3::Zero());
    return reference_normals(mesh, NearestNeighbors(points), normals, neighbors);
}

std::vector<Vec3> reference_normals(const Mesh& mesh, const NearestNeighbors& index, const std::vector<Vec3>& normals,
                                    int neighbors, double* sign) {
    if (neighbors < 1) throw InvalidInput("reference_normals: neighbors must be at least 1");
    if (index.size() != normals.size()) throw InvalidInput("reference_normals: one normal per point");
    const size_t nf = mesh.quads.size();
    std::vector<Vec3> out(nf, Vec3::Zero());
    if (sign) *sign = 1.0;
    if (index.size() == 0) return out;
    std::vector<uint32_t> idx;
    std::vector<double> d2;
    double agreement = 0.0;
    for (size_t f = 0; f < nf; ++f) {
        out[f] = oriented_normal_at(index, normals, quad_centre(mesh.vertices, mesh.quads[f]), neighbors, idx, d2);
        agreement += out[f].dot(area_normal(mesh.vertices, mesh.quads[f]));
    }
    if (agreement < 0.0) {
        for (Vec3& n : out) n = -n;
        if (sign) *sign = -1.0;
    }
    return out;
}

bool is_folded(const std::vector<Vec3>& v, const Quad& q, const Vec3& reference) {
    return is_steep(v, q, reference, 0.0);  // a zero normal or reference: never
}

std::vector<uint8_t> folded_faces(const Mesh& mesh, const std::vector<Vec3>& reference) {
    if (reference.size() != mesh.quads.size()) throw InvalidInput("folded_faces: one reference normal per face");
    std::vector<uint8_t> folded(mesh.quads.size(), 0);
    for (size_t f = 0; f < folded.size(); ++f) folded[f] = is_folded(mesh.vertices, mesh.quads[f], reference[f]);
    return folded;
}

OrientedSamples oriented_samples(const SampleSurface& surface, const UntangleOptions& options) {
    OrientedSamples out;
    const std::vector<Vec3f>& all = surface.samples();
    const size_t stride = options.max_samples > 0 ? std::max<size_t>(1, (all.size() + size_t(options.max_samples) - 1) / size_t(options.max_samples)) : 1;
    out.points.reserve(all.size() / stride + 1);
    for (size_t i = 0; i < all.size(); i += stride) out.points.push_back(all[i].cast<double>());
    OrientationOptions oo;
    oo.threads = options.threads;
    out.normals = oriented_normals(out.points, oo);
    return out;
}

namespace {

void check_options(const UntangleOptions& options) {
    if (options.reference_neighbors < 1 || options.grow_rings < 0 || options.retry_grow_rings < 0 ||
        options.projection_rounds < 0 || !(options.distance_tolerance >= 0.0) || !(options.max_region_share > 0.0))
        throw InvalidInput("untangle: ring counts, rounds and tolerances must not be negative");
}

}  // namespace

UntangleStats untangle(Mesh& mesh, const SampleSurface& surface, const UntangleOptions& options, Progress* progress) {
    check_options(options);
    if (mesh.quads.size() < 6) return {};
    return untangle(mesh, surface, oriented_samples(surface, options), options, progress);
}

UntangleStats untangle(Mesh& mesh, const SampleSurface& surface, const OrientedSamples& oriented,
                       const UntangleOptions& options, Progress* progress) {
    check_options(options);
    UntangleStats stats;
    const size_t nf = mesh.quads.size();
    if (nf < 6) return stats;
    const std::vector<Vec3> reference =
        reference_normals(mesh, oriented.points, oriented.normals, options.reference_neighbors);
    std::vector<uint8_t> folded = folded_faces(mesh, reference);
    for (uint8_t f : folded) stats.folded_before += f;
    if (stats.folded_before == 0) return stats;
    const FaceTopology t(mesh);
    std::vector<uint8_t> mark(nf, 0);
    std::vector<int32_t> local(mesh.vertices.size(), -1);
    const size_t max_faces = std::max<size_t>(4, size_t(options.max_region_share * double(nf)));

    // Connected components (across edges) of the folded faces grown by grow_rings.
    const std::vector<std::vector<int32_t>> components = folded_components(mesh, t, folded, options.grow_rings, mark);
    stats.regions = int64_t(components.size());
    // Each region is tried as it is, then grown ring by ring (from its faces still folded) up to
    // retry_grow_rings: a pleat's boundary loop is simple in the region's plane only once the
    // region reaches past the part of the surface the pleat overlaps.
    // A region partly unfolded goes on, grown, from its faces still folded.
    for (size_t c = 0; c < components.size(); ++c) {
        for (int rings = options.grow_rings; rings <= std::max(options.grow_rings, options.retry_grow_rings); ++rings) {
            std::vector<int32_t> faces;
            if (rings == options.grow_rings) {
                faces = components[c];
            } else {
                std::vector<int32_t> still;
                for (int32_t f : components[c])
                    if (is_folded(mesh.vertices, mesh.quads[size_t(f)], reference[size_t(f)])) still.push_back(f);
                if (still.empty()) break;
                faces = grow(mesh, t, still, rings, mark);
            }
            Region r;
            if (!(faces.size() <= max_faces && make_disk(mesh, t, faces, mark, r) && r.faces.size() <= max_faces)) {
                ++stats.not_disk;
                continue;
            }
            if (reembed(mesh, r, surface, reference, options, local, stats)) {
                ++stats.untangled;
            }
        }
        if (progress) progress->update(double(c + 1) / double(components.size()));
    }
    folded = folded_faces(mesh, reference);
    for (uint8_t f : folded) stats.folded_after += f;
    return stats;
}

SampleUnfoldStats unfold_on_samples(Mesh& mesh, const SampleSurface& surface, const OrientedSamples& oriented,
                                    const std::vector<uint8_t>& target, const SampleUnfoldOptions& options,
                                    Progress* progress) {
    if (options.max_rings < 0 || options.rounds < 0 || options.reference_neighbors < 1 || !(options.max_region_share >= 0.0))
        throw InvalidInput("unfold_on_samples: ring and round counts must not be negative, reference_neighbors must be at least 1");
    const size_t nf = mesh.quads.size();
    if (target.size() != nf)
        throw InvalidInput("unfold_on_samples: target must hold one flag per face (" + std::to_string(nf) + "), not " +
                           std::to_string(target.size()));
    SampleUnfoldStats stats;
    if (nf < 6) return stats;
    const std::vector<Vec3> reference =
        reference_normals(mesh, oriented.points, oriented.normals, options.reference_neighbors);
    std::vector<uint8_t> folded(nf, 0);
    for (size_t f = 0; f < nf; ++f) folded[f] = is_steep(mesh.vertices, mesh.quads[f], reference[f], options.steep_cosine);
    if (std::find(folded.begin(), folded.end(), uint8_t(1)) == folded.end()) return stats;
    const FaceTopology t(mesh);
    std::vector<uint8_t> mark(nf, 0);
    const double max_faces = options.max_region_share * double(nf);
    std::vector<std::vector<int32_t>> components = folded_components(mesh, t, folded, 1, mark);
    for (size_t c = 0; c < components.size(); ++c) {
        std::vector<int32_t>& comp = components[c];
        if (std::none_of(comp.begin(), comp.end(), [&](int32_t f) { return target[size_t(f)] != 0; })) continue;
        // Grown until the region reaches past the pleat: on the clean torus (seed 4, 3000 faces) one
        // opened only at 9 rings, a fifth of the mesh (measured with the full projection each round).
        for (int rings = 2; rings <= options.max_rings; rings += std::max(1, rings / 2)) {
            std::vector<int32_t> still;
            for (int32_t f : comp)
                if (is_steep(mesh.vertices, mesh.quads[size_t(f)], reference[size_t(f)], options.steep_cosine)) still.push_back(f);
            if (still.empty()) break;
            const std::vector<int32_t> region = grow(mesh, t, still, rings, mark);
            if (double(region.size()) > max_faces) break;
            ++stats.tried;
            if (relax_on_samples(mesh, t, surface, reference, region, options, mark)) {
                ++stats.kept;
                std::vector<int32_t> merged;
                std::set_union(comp.begin(), comp.end(), region.begin(), region.end(), std::back_inserter(merged));
                comp.swap(merged);
            }
        }
        if (progress) progress->update(double(c + 1) / double(components.size()));
    }
    return stats;
}

}  // namespace scanquad
