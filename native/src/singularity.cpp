#include "singularity.h"

#include "face_grid.h"

#include "edge_rotation.h"
#include "exceptions.h"
#include "knn.h"
#include "mesh_check.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>

namespace scanquad {
namespace {

int64_t dev(int64_t valence) { return (valence - 4) * (valence - 4); }

// Subtracted from a folded quad's collapse cost: folded quads collapse before every other (costs
// stay far below it). Clean tori and mugs at 2000-4000 faces (seeds 0-4, quality preset): bad
// quads 21 to 11, folded quads 177 to 121, against the same tests without this order.
constexpr double kFoldedFirst = 1000.0;
// Not when more than this share of the quads is folded, nor the doublet retiling: the base is then
// too coarse for the shape (kitten at 248 faces, quality preset: 40% of its 82-face base), its
// folds are no local pleats, and collapsing them first costs valence and corners (valence 4 86.4%
// instead of 89.2%).
constexpr double kFoldedFirstMostShare = 0.15;

class Editor {
public:
    Editor(Mesh& mesh, const SampleSurface& surface, std::vector<Box3>& bounds, const SingularityOptions& options)
        : m_(mesh), surface_(surface), bounds_(bounds), options_(options),
          face_alive_(mesh.quads.size(), 1), vf_(mesh.vertices.size()), face_cell_(2.0 * mean_edge(mesh)), faces_(mesh, face_cell_) {
        for (size_t f = 0; f < m_.quads.size(); ++f)
            for (int32_t v : m_.quads[f]) vf_[size_t(v)].push_back(int32_t(f));
        alive_faces_ = int64_t(m_.quads.size());
        bounds_.resize(m_.vertices.size());
        if (options.oriented && !options.oriented->points.empty()) {
            if (options.oriented->normals.size() != options.oriented->points.size())
                throw InvalidInput("reduce_singularities: one oriented normal per oriented sample");
            oriented_ = std::make_unique<NearestNeighbors>(options.oriented->points);
            // One sign per piece (reference_normals): the side the quads agree with, area-weighted.
            double agreement = 0.0;
            for (const Quad& q : m_.quads)
                agreement += reference(q).dot((pos(q[2]) - pos(q[0])).cross(pos(q[3]) - pos(q[1])));
            if (agreement < 0.0) sign_ = -1.0;
        }
    }

    // Whether folded quads collapse first while simplifying (kFoldedFirst).
    void collapse_folded_first(bool on) { folded_first_ = on; }

    // Quads facing against the samples' orientation (0 without it).
    int64_t folded_count() const {
        int64_t n = 0;
        for (size_t f = 0; f < m_.quads.size(); ++f) n += face_alive_[f] && folded(m_.quads[f]);
        return n;
    }

    int64_t valence(int32_t v) const { return int64_t(vf_[size_t(v)].size()); }

    int64_t faces() const { return alive_faces_; }

    // Best-first simplification down to `target` faces: doublets first, then rounds over every
    // quad's two diagonals in order of cost. A candidate whose cost rose since it was ranked waits
    // for the next round. When no collapse passes the geometric tests, they are relaxed in steps
    // (counted in stats.relaxed). Returns false when even the link conditions leave none.
    bool simplify_to(int64_t target, SingularityStats& stats) {
        int relax = 0;
        for (int32_t v = 0; v < int32_t(vf_.size()) && alive_faces_ > target; ++v)
            if (valence(v) == 2 && remove_doublet(v)) ++stats.doublets;
        struct Candidate {
            double cost;
            int32_t face;
            int diagonal;
        };
        std::vector<Candidate> candidates;
        while (alive_faces_ > target) {
            candidates.clear();
            for (int32_t f = 0; f < int32_t(m_.quads.size()); ++f)
                if (face_alive_[size_t(f)]) {
                    const double priority = fold_priority(m_.quads[size_t(f)]);  // one lookup for both diagonals
                    for (int o = 0; o < 2; ++o) candidates.push_back({shape_cost(f, o) - priority, f, o});
                }
            std::sort(candidates.begin(), candidates.end(), [](const Candidate& x, const Candidate& y) {
                return x.cost != y.cost ? x.cost < y.cost : x.face != y.face ? x.face < y.face : x.diagonal < y.diagonal;
            });
            // A quarter of the surplus per round, then the helpful operations around them.
            const int64_t most = std::max<int64_t>(1, (alive_faces_ - target + 3) / 4);
            int64_t applied = 0;
            for (const Candidate& c : candidates) {
                if (alive_faces_ <= target || applied >= most) break;
                if (!face_alive_[size_t(c.face)] || collapse_cost(c.face, c.diagonal) > c.cost) continue;
                if (collapse(c.face, c.diagonal, relax)) ++stats.collapses, ++applied;
            }
            if (applied == 0) {
                if (relax == 2) return false;
                ++relax, ++stats.relaxed;
                continue;
            }
            for (int pass = 0; pass < options_.max_passes; ++pass)
                if (sweep(stats) == 0 && lookahead(stats) == 0) break;
        }
        return true;
    }

    // One sweep: doublets, collapses (down to the target face count), then rotations. Returns the
    // number of operations applied.
    int64_t sweep(SingularityStats& stats) {
        int64_t applied = 0;
        const int64_t floor = std::max<int64_t>(6, options_.target_faces);  // collapses never go below the target
        for (int32_t v = 0; v < int32_t(vf_.size()) && alive_faces_ > floor; ++v)
            if (valence(v) == 2 && remove_doublet(v)) ++stats.doublets, ++applied;
        if (options_.collapses)
            for (int32_t f = 0; f < int32_t(m_.quads.size()) && alive_faces_ > floor; ++f)
                if (face_alive_[size_t(f)] && try_collapse(f)) ++stats.collapses, ++applied;
        for (int32_t f = 0; f < int32_t(m_.quads.size()); ++f)
            for (int k = 0; k < 4 && face_alive_[size_t(f)]; ++k) {
                const int32_t u = m_.quads[size_t(f)][size_t(k)], v = m_.quads[size_t(f)][size_t((k + 1) % 4)];
                if (u < v && try_rotate(f, k)) ++stats.rotations, ++applied;
            }
        for (int32_t v = 0; v < int32_t(vf_.size()); ++v)
            if (!vf_[size_t(v)].empty() && try_rotate_vertex(v)) ++stats.vertex_rotations, ++applied;
        return applied;
    }

    // Drops dead faces and vertices; bounds follow.
    void compact() {
        std::vector<int32_t> map(m_.vertices.size(), -1);
        std::vector<Vec3> vertices;
        std::vector<Box3> boxes;
        for (size_t v = 0; v < m_.vertices.size(); ++v)
            if (!vf_[v].empty()) {
                map[v] = int32_t(vertices.size());
                vertices.push_back(m_.vertices[v]);
                boxes.push_back(bounds_[v]);
            }
        std::vector<Quad> quads;
        for (size_t f = 0; f < m_.quads.size(); ++f)
            if (face_alive_[f]) {
                Quad q = m_.quads[f];
                for (int32_t& v : q) v = map[size_t(v)];
                quads.push_back(q);
            }
        m_.vertices = std::move(vertices);
        m_.quads = std::move(quads);
        bounds_ = std::move(boxes);
    }

private:
    const Vec3& pos(int32_t v) const { return m_.vertices[size_t(v)]; }

    // The samples' outward normal about quad q's centre, as reference_normals finds it.
    Vec3 reference(const Quad& q) const {
        return sign_ * oriented_normal_at(*oriented_, options_.oriented->normals,
                                          0.25 * (pos(q[0]) + pos(q[1]) + pos(q[2]) + pos(q[3])),
                                          options_.reference_neighbors, knn_idx_, knn_d2_);
    }

    bool folded(const Quad& q) const { return oriented_ && is_folded(m_.vertices, q, reference(q)); }

    int count_folded(const std::vector<Quad>& quads) const {
        int n = 0;
        for (const Quad& q : quads) n += folded(q);
        return n;
    }

    bool is_edge(int32_t a, int32_t c) const {
        for (int32_t f : vf_[size_t(a)]) {
            const Quad& q = m_.quads[size_t(f)];
            const int k = corner_of(q, a);
            if (q[size_t((k + 1) % 4)] == c || q[size_t((k + 3) % 4)] == c) return true;
        }
        return false;
    }

    void neighbors(int32_t v, std::vector<int32_t>& out) const {
        out.clear();
        for (int32_t f : vf_[size_t(v)]) {
            const Quad& q = m_.quads[size_t(f)];
            const int k = corner_of(q, v);
            out.push_back(q[size_t((k + 1) % 4)]);
            out.push_back(q[size_t((k + 3) % 4)]);
        }
        std::sort(out.begin(), out.end());
        out.erase(std::unique(out.begin(), out.end()), out.end());
    }

    // Faces holding both a and c, other than those in `except`.
    bool share_face(int32_t a, int32_t c, std::initializer_list<int32_t> except) const {
        for (int32_t f : vf_[size_t(a)]) {
            if (std::find(except.begin(), except.end(), f) != except.end()) continue;
            if (corner_of(m_.quads[size_t(f)], c) >= 0) return true;
        }
        return false;
    }

    void set_face(int32_t f, const Quad& q) {
        for (int32_t v : m_.quads[size_t(f)]) {
            auto& l = vf_[size_t(v)];
            l.erase(std::find(l.begin(), l.end(), f));
        }
        m_.quads[size_t(f)] = q;
        for (int32_t v : q) vf_[size_t(v)].push_back(f);
        faces_.update(f);
    }

    void kill_face(int32_t f) {
        for (int32_t v : m_.quads[size_t(f)]) {
            auto& l = vf_[size_t(v)];
            l.erase(std::find(l.begin(), l.end(), f));
        }
        face_alive_[size_t(f)] = 0;
        --alive_faces_;
        faces_.remove(f);
    }

    static double mean_edge(const Mesh& m) {
        double sum = 0.0;
        for (const Quad& q : m.quads)
            for (int k = 0; k < 4; ++k) sum += (m.vertices[size_t(q[size_t(k)])] - m.vertices[size_t(q[size_t((k + 1) % 4)])]).norm();
        return m.quads.empty() ? 1.0 : sum / double(4 * m.quads.size());
    }

    // Whether more of an operation's new quads meet a face they share no vertex with than did
    // before (issue 23: an operation may not make the surface intersect itself more).
    bool meets_other_faces(const std::vector<Quad>& quads, int meeting_before) const {
        if (!options_.no_new_intersections) return false;
        int meeting = 0;
        for (const Quad& q : quads)
            if (faces_.meets(q) && ++meeting > meeting_before) return true;
        return false;
    }
    int count_meeting(const std::vector<Quad>& quads) const {
        if (!options_.no_new_intersections) return 0;
        int meeting = 0;
        for (const Quad& q : quads) meeting += faces_.meets(q);
        return meeting;
    }

    // Mean distance from `samples` to the quads (each as two triangles along 0-2).
    double region_distance(const std::vector<uint32_t>& samples, const std::vector<Quad>& quads) const {
        if (samples.empty() || quads.empty()) return 0.0;
        double sum = 0.0;
        for (uint32_t s : samples) {
            const Vec3 p = surface_.samples()[s].cast<double>();
            double best = HUGE_VAL;
            for (const Quad& q : quads)
                best = std::min({best, point_triangle_distance(p, pos(q[0]), pos(q[1]), pos(q[2])),
                                 point_triangle_distance(p, pos(q[0]), pos(q[2]), pos(q[3]))});
            sum += best;
        }
        return sum / double(samples.size());
    }

    struct Region {
        int folded = 0;   // quads facing against the samples' orientation
        int meeting = 0;  // quads meeting a face they share no vertex with
        double min_sine = 1.0, edge = 0.0, distance = 0.0;
        Vec3 normal = Vec3::Zero();
        std::vector<uint32_t> samples;
    };

    // Geometry of the faces before an operation.
    Region measure(const std::vector<Quad>& quads) const {
        Region r;
        int64_t edges = 0;
        std::vector<int32_t> corners;
        for (const Quad& q : quads) {
            r.min_sine = std::min(r.min_sine, min_corner_sine(m_.vertices, q));
            r.normal += quad_normal(m_.vertices, q);
            for (int k = 0; k < 4; ++k) {
                r.edge += (pos(q[size_t(k)]) - pos(q[size_t((k + 1) % 4)])).norm();
                ++edges;
                corners.push_back(q[size_t(k)]);
            }
        }
        r.edge /= double(std::max<int64_t>(1, edges));
        // Each corner's samples once (most corners are shared by several of the quads).
        std::sort(corners.begin(), corners.end());
        corners.erase(std::unique(corners.begin(), corners.end()), corners.end());
        std::vector<uint32_t> idx;
        for (int32_t v : corners) {
            surface_.nearest(pos(v), 6, idx);
            r.samples.insert(r.samples.end(), idx.begin(), idx.end());
        }
        std::sort(r.samples.begin(), r.samples.end());
        r.samples.erase(std::unique(r.samples.begin(), r.samples.end()), r.samples.end());
        r.distance = region_distance(r.samples, quads);
        r.folded = count_folded(quads);
        r.meeting = count_meeting(quads);
        return r;
    }

    // Whether the faces after an operation (with the current positions) are acceptable.
    bool folds_nothing(const Region& before, const std::vector<Quad>& quads) const {
        if (meets_other_faces(quads, before.meeting)) return false;
        if (before.folded > 0) return count_folded(quads) < before.folded;
        for (const Quad& q : quads)
            if (!(quad_normal(m_.vertices, q).dot(before.normal) > 0.0)) return false;
        return count_folded(quads) == 0;
    }

    bool acceptable(const Region& before, const std::vector<Quad>& quads) const {
        if (meets_other_faces(quads, before.meeting)) return false;
        // Around folded quads the region's mean normal means little: fewer folded quads is the
        // test. When later stages repair corners (corner_floor lowered), the corners may get worse
        // too (clean tori and mugs, quality preset: 12 bad quads left instead of 25); otherwise
        // they may not (detail preset, armadillo: bad quads 0.5% where they were 1.1% without the test).
        if (before.folded > 0) {
            if (!(count_folded(quads) < before.folded)) return false;
            if (options_.corner_floor >= kBadCornerSine) {
                double worst = 1.0;
                for (const Quad& q : quads) worst = std::min(worst, min_corner_sine(m_.vertices, q));
                if (worst < std::min(before.min_sine, options_.corner_floor)) return false;
            }
            return region_distance(before.samples, quads) <= before.distance + options_.distance_tolerance * before.edge;
        }
        if (count_folded(quads) > 0) return false;
        double min_sine = 1.0;
        for (const Quad& q : quads) {
            if (!(quad_normal(m_.vertices, q).dot(before.normal) > 0.0)) return false;  // folds
            min_sine = std::min(min_sine, min_corner_sine(m_.vertices, q));
        }
        if (min_sine < std::min(before.min_sine, options_.corner_floor)) return false;
        return region_distance(before.samples, quads) <= before.distance + options_.distance_tolerance * before.edge;
    }

    bool remove_doublet(int32_t v) {
        if (alive_faces_ <= 6) return false;
        const int32_t f1 = vf_[size_t(v)][0], f2 = vf_[size_t(v)][1];
        const Quad q1 = m_.quads[size_t(f1)], q2 = m_.quads[size_t(f2)];
        const int k = corner_of(q1, v);
        const int32_t a = q1[size_t((k + 1) % 4)], b = q1[size_t((k + 2) % 4)], c = q1[size_t((k + 3) % 4)];
        const int l = corner_of(q2, v);
        if (q2[size_t((l + 1) % 4)] != c || q2[size_t((l + 3) % 4)] != a) return false;
        const int32_t d = q2[size_t((l + 2) % 4)];
        if (b == d || valence(a) < 4 || valence(c) < 4) return false;
        const Quad merged{a, b, c, d};
        const Region before = measure({q1, q2});
        if (!acceptable(before, {merged})) return false;
        kill_face(f2);
        set_face(f1, merged);
        return true;
    }

public:
    // A vertex of valence 2 always leaves a flat or reflex corner. Where an edge neighbour has
    // valence 3 (or the removal fails its tests, or the face count is already the target), no
    // operation above removes it. Its two quads with the third quads of its valence-3 neighbours
    // form a disc bounded by four edges; the disc is retiled as a quad inside a quad:
    // four new vertices of valence 3 halfway from the ring's centre to its corners (on the samples'
    // fit), five faces. Only the link conditions are tested: such doublets sit in pleats, where no
    // placement passes the geometric tests, and the untangling, smoothing and corner repair place
    // the vertices (clean tori, quality preset: none of 3 retiled with the tests, 2 with a fold test
    // alone, all without). Returns the faces added (5 minus the disc's), 0 when the disc is no such.
    int64_t retile_doublet(int32_t v) {
        if (valence(v) != 2) return 0;
        const int32_t f1 = vf_[size_t(v)][0], f2 = vf_[size_t(v)][1];
        std::vector<int32_t> patch{f1, f2};
        const Quad& q1 = m_.quads[size_t(f1)];
        const int k = corner_of(q1, v);
        for (int32_t w : {q1[size_t((k + 1) % 4)], q1[size_t((k + 3) % 4)]})
            if (valence(w) == 3)
                for (int32_t g : vf_[size_t(w)]) patch.push_back(g);
        std::sort(patch.begin(), patch.end());
        patch.erase(std::unique(patch.begin(), patch.end()), patch.end());
        const auto in_patch = [&](int32_t g) { return std::binary_search(patch.begin(), patch.end(), g); };
        // The ring: the patch's edges without their twin in it, as one cycle of four vertices.
        std::vector<std::pair<int32_t, int32_t>> boundary;
        for (int32_t g : patch)
            for (int e = 0; e < 4; ++e) {
                const int32_t x = m_.quads[size_t(g)][size_t(e)], y = m_.quads[size_t(g)][size_t((e + 1) % 4)];
                bool twin = false;
                for (int32_t h : vf_[size_t(y)]) {
                    if (!in_patch(h)) continue;
                    const int l = corner_of(m_.quads[size_t(h)], y);
                    twin |= m_.quads[size_t(h)][size_t((l + 1) % 4)] == x;
                }
                if (!twin) boundary.emplace_back(x, y);
            }
        if (boundary.size() != 4) return 0;
        std::array<int32_t, 4> ring{boundary[0].first, -1, -1, -1};
        for (int i = 1; i <= 4; ++i) {
            int32_t next = -1;
            for (const auto& [x, y] : boundary)
                if (x == ring[size_t(i - 1)]) next = next < 0 ? y : -2;
            if (next < 0 || (i < 4 && std::find(ring.begin(), ring.begin() + i, next) != ring.begin() + i)) return 0;
            if (i < 4) ring[size_t(i)] = next;
            else if (next != ring[0]) return 0;
        }
        // Every other vertex of the patch lies inside it: all its faces are the patch's.
        Box3 box;
        for (int32_t g : patch) {
            for (int32_t u : m_.quads[size_t(g)]) {
                if (std::find(ring.begin(), ring.end(), u) != ring.end()) continue;
                for (int32_t h : vf_[size_t(u)])
                    if (!in_patch(h)) return 0;
                box.extend(bounds_[size_t(u)]);
            }
        }
        // Each ring vertex keeps two faces of the disc and at least valence 3.
        for (int32_t r : ring) {
            int64_t inside = 0;
            for (int32_t g : vf_[size_t(r)]) inside += in_patch(g);
            if (valence(r) - inside + 2 < 3) return 0;
        }
        const Vec3 centre = 0.25 * (pos(ring[0]) + pos(ring[1]) + pos(ring[2]) + pos(ring[3]));
        const int32_t first = int32_t(m_.vertices.size());
        for (int32_t r : ring) {
            const Vec3 half = 0.5 * (centre + pos(r));
            Vec3 projected;
            surface_.project(half, projected);
            if (!box.isEmpty()) projected = projected.cwiseMax(box.min()).cwiseMin(box.max());
            m_.vertices.push_back(projected.allFinite() ? projected : half);
        }
        std::vector<Quad> new_quads{{first, first + 1, first + 2, first + 3}};
        for (int32_t i = 0; i < 4; ++i)
            new_quads.push_back({ring[size_t(i)], ring[size_t((i + 1) % 4)], first + (i + 1) % 4, first + i});
        vf_.resize(m_.vertices.size());
        bounds_.resize(m_.vertices.size(), box);
        for (size_t j = 0; j < new_quads.size(); ++j) {
            if (j < patch.size()) {
                set_face(patch[j], new_quads[j]);
                continue;
            }
            m_.quads.push_back(new_quads[j]);
            face_alive_.push_back(1);
            faces_.update(int32_t(m_.quads.size() - 1));
            ++alive_faces_;
            for (int32_t u : new_quads[j]) vf_[size_t(u)].push_back(int32_t(m_.quads.size() - 1));
        }
        return int64_t(new_quads.size() - patch.size());
    }

    // The editable state, to undo a step that could not reach the face count.
    struct State {
        Mesh mesh;
        std::vector<Box3> bounds;
        std::vector<uint8_t> face_alive;
        std::vector<std::vector<int32_t>> vf;
        int64_t alive_faces;
    };
    State state() const { return {m_, bounds_, face_alive_, vf_, alive_faces_}; }
    void restore(State s) {
        m_ = std::move(s.mesh);
        bounds_ = std::move(s.bounds);
        face_alive_ = std::move(s.face_alive);
        vf_ = std::move(s.vf);
        alive_faces_ = s.alive_faces;
        faces_ = FaceGrid(m_, face_cell_);
        for (size_t f = 0; f < face_alive_.size(); ++f)
            if (!face_alive_[f]) faces_.remove(int32_t(f));
    }

private:
    int64_t collapse_delta(const Quad& q, int o) const {
        const int32_t a = q[size_t(o)], b = q[size_t(o + 1)], c = q[size_t(o + 2)], d = q[size_t((o + 3) % 4)];
        return dev(valence(a) + valence(c) - 2) - dev(valence(a)) - dev(valence(c)) + dev(valence(b) - 1) -
               dev(valence(b)) + dev(valence(d) - 1) - dev(valence(d));
    }

    // Valence-deviation change plus the diagonal's length in the quad's mean edge lengths.
    double shape_cost(int32_t f, int o) const {
        const Quad& q = m_.quads[size_t(f)];
        double perimeter = 0.0;
        for (int k = 0; k < 4; ++k) perimeter += (pos(q[size_t(k)]) - pos(q[size_t((k + 1) % 4)])).norm();
        const double diagonal = (pos(q[size_t(o)]) - pos(q[size_t(o + 2)])).norm();
        return double(collapse_delta(q, o)) + options_.diagonal_weight * diagonal / std::max(1e-300, 0.25 * perimeter);
    }

    // What a folded quad's collapse cost is lowered by (kFoldedFirst), 0 for the others.
    double fold_priority(const Quad& q) const { return folded_first_ && folded(q) ? kFoldedFirst : 0.0; }

    // The cost simplification ranks collapses by: folded quads first, then the shape cost.
    double collapse_cost(int32_t f, int o) const { return shape_cost(f, o) - fold_priority(m_.quads[size_t(f)]); }

    bool try_collapse(int32_t f) {
        if (alive_faces_ <= 6) return false;
        const Quad q = m_.quads[size_t(f)];
        // The diagonal whose collapse lowers the deviation most first.
        int64_t delta[2];
        for (int o = 0; o < 2; ++o) delta[o] = collapse_delta(q, o);
        const int first = delta[1] < delta[0] ? 1 : 0;
        for (int o : {first, 1 - first}) {
            if (delta[o] >= 0) continue;
            if (collapse(f, o)) return true;
        }
        return false;
    }

    // relax 0: every geometric test; 1: folds only; 2: none (the link conditions still hold).
    bool collapse(int32_t f, int o, int relax = 0) {
        const Quad q = m_.quads[size_t(f)];
        const int32_t a = q[size_t(o)], b = q[size_t(o + 1)], c = q[size_t(o + 2)], d = q[size_t((o + 3) % 4)];
        if (valence(b) < 4 || valence(d) < 4) return false;
        // Link condition: a and c share exactly the neighbours b and d, and only the face f.
        std::vector<int32_t> na, nc, common;
        neighbors(a, na);
        neighbors(c, nc);
        std::set_intersection(na.begin(), na.end(), nc.begin(), nc.end(), std::back_inserter(common));
        if (common.size() != 2 || !((common[0] == b && common[1] == d) || (common[0] == d && common[1] == b)))
            return false;
        if (share_face(a, c, {f})) return false;
        // The region: every face of a and c.
        std::vector<int32_t> faces = vf_[size_t(a)];
        for (int32_t g : vf_[size_t(c)])
            if (g != f) faces.push_back(g);
        std::vector<Quad> old_quads, new_quads;
        for (int32_t g : faces) {
            old_quads.push_back(m_.quads[size_t(g)]);
            if (g == f) continue;
            Quad n = m_.quads[size_t(g)];
            for (int32_t& v : n)
                if (v == c) v = a;
            new_quads.push_back(n);
        }
        const Region before = measure(old_quads);
        const Vec3 pa = pos(a), pc = pos(c);
        Box3 box = bounds_[size_t(a)];
        box.extend(bounds_[size_t(c)]);
        Vec3 mid = 0.5 * (pa + pc), projected;
        surface_.project(mid, projected);
        if (!box.isEmpty()) projected = projected.cwiseMax(box.min()).cwiseMin(box.max());
        for (const Vec3& candidate : {projected, mid, pa, pc}) {
            if (!candidate.allFinite()) continue;
            m_.vertices[size_t(a)] = candidate;
            if (relax == 0 && !acceptable(before, new_quads)) continue;
            if (relax == 1 && !folds_nothing(before, new_quads)) continue;
            // Apply: f goes, c's faces take a.
            kill_face(f);
            const std::vector<int32_t> moved = vf_[size_t(c)];
            for (int32_t g : moved) {
                Quad n = m_.quads[size_t(g)];
                for (int32_t& v : n)
                    if (v == c) v = a;
                set_face(g, n);
            }
            for (int32_t g : vf_[size_t(a)]) faces_.update(g);  // a moved
            bounds_[size_t(a)] = box;
            return true;
        }
        m_.vertices[size_t(a)] = pa;
        return false;
    }

public:
    // A neutral rotation is kept only when a helpful operation follows it at once, inside the
    // faces it touched (it moves a singularity next to its partner): a two-step search across the
    // plateaus of the valence deviation, where single greedy steps stop.
    int64_t lookahead(SingularityStats& stats) {
        int64_t applied = 0;
        const int64_t floor = std::max<int64_t>(6, options_.target_faces);
        std::vector<int32_t> nearby;
        for (int32_t f = 0; f < int32_t(m_.quads.size()); ++f)
            for (int k = 0; k < 4 && face_alive_[size_t(f)]; ++k) {
                const int32_t u = m_.quads[size_t(f)][size_t(k)], v = m_.quads[size_t(f)][size_t((k + 1) % 4)];
                if (u > v || !try_rotate(f, k, 0)) continue;
                if (last_delta_ < 0) {
                    ++stats.rotations, ++applied;
                    continue;
                }
                const Rotation undo = last_;
                nearby.clear();
                for (int side = 0; side < 2; ++side)
                    for (int32_t w : m_.quads[size_t(side ? undo.f2 : undo.f1)])
                        nearby.insert(nearby.end(), vf_[size_t(w)].begin(), vf_[size_t(w)].end());
                std::sort(nearby.begin(), nearby.end());
                nearby.erase(std::unique(nearby.begin(), nearby.end()), nearby.end());
                bool followed = false;
                for (size_t i = 0; i < nearby.size() && !followed; ++i) {
                    const int32_t g = nearby[i];
                    for (int j = 0; j < 4 && !followed && face_alive_[size_t(g)]; ++j) {
                        const int32_t x = m_.quads[size_t(g)][size_t(j)], y = m_.quads[size_t(g)][size_t((j + 1) % 4)];
                        if (x < y && try_rotate(g, j)) followed = true, stats.rotations += 2;
                    }
                    if (!followed && options_.collapses && alive_faces_ > floor && face_alive_[size_t(g)] &&
                        try_collapse(g))
                        followed = true, ++stats.rotations, ++stats.collapses;
                }
                if (followed) {
                    ++applied;
                } else {
                    set_face(undo.f2, undo.q2);
                    set_face(undo.f1, undo.q1);
                }
            }
        return applied;
    }

private:
    // Vertex rotation (Tarini et al. 2010): every edge at v turns one step about v, so its edge
    // neighbours lose one valence and its diagonal neighbours gain one; v keeps its valence.
    bool try_rotate_vertex(int32_t v) {
        const size_t n = vf_[size_t(v)].size();
        if (n < 3 || n > 12) return false;
        // The fan in order: face i is (v, e[i], d[i], e[i+1]).
        std::array<int32_t, 12> fan{}, e{}, d{};
        fan[0] = vf_[size_t(v)][0];
        for (size_t i = 0; i < n; ++i) {
            const Quad& q = m_.quads[size_t(fan[i])];
            const int k = corner_of(q, v);
            e[i] = q[size_t((k + 1) % 4)];
            d[i] = q[size_t((k + 2) % 4)];
            const int32_t next_edge = q[size_t((k + 3) % 4)];
            if (i + 1 == n) {
                if (next_edge != e[0]) return false;
                break;
            }
            int32_t next = -1;  // the face across (v, next_edge)
            for (int32_t g : vf_[size_t(v)]) {
                const Quad& r = m_.quads[size_t(g)];
                const int l = corner_of(r, v);
                if (g != fan[i] && r[size_t((l + 1) % 4)] == next_edge) next = g;
            }
            if (next < 0) return false;
            fan[i + 1] = next;
        }
        for (size_t i = 0; i < n; ++i) {
            if (valence(e[i]) < 4) return false;  // would fall below 3
            for (size_t j = 0; j < n; ++j)
                if (j != i && (d[i] == d[j] || d[i] == e[j])) return false;
            if (is_edge(v, d[i])) return false;
        }
        int64_t delta = 0;
        for (size_t i = 0; i < n; ++i)
            delta += dev(valence(e[i]) - 1) - dev(valence(e[i])) + dev(valence(d[i]) + 1) - dev(valence(d[i]));
        if (delta >= 0) return false;
        std::vector<Quad> old_quads, new_quads;
        for (size_t i = 0; i < n; ++i) {
            old_quads.push_back(m_.quads[size_t(fan[i])]);
            new_quads.push_back(Quad{v, d[i], e[(i + 1) % n], d[(i + 1) % n]});
        }
        const Region before = measure(old_quads);
        if (!acceptable(before, new_quads)) return false;
        for (size_t i = 0; i < n; ++i) set_face(fan[i], new_quads[i]);
        return true;
    }

    struct Rotation {
        int32_t f1 = -1, f2 = -1;
        Quad q1{}, q2{};
    };

    // Rotates the edge from corner k to k+1 of face f1 when that changes the valence deviation by
    // at most `max_delta` (and by the least of the two ways); the faces before go to last_.
    bool try_rotate(int32_t f1, int k, int64_t max_delta = -1) {
        EdgeHexagon h;
        const auto faces_around = [&](int32_t x) {
            const std::vector<int32_t>& l = vf_[size_t(x)];
            return std::make_pair(l.data(), l.data() + l.size());
        };
        if (!edge_hexagon(m_.quads, f1, k, faces_around, h)) return false;
        const int32_t u = h.u, v = h.v, a = h.a, b = h.b, c = h.c, d = h.d, f2 = h.f2;
        if (valence(u) < 4 || valence(v) < 4) return false;
        const Quad q1 = m_.quads[size_t(f1)], q2 = m_.quads[size_t(f2)];
        // Option 0: diagonal a-c; option 1: diagonal b-d.
        int64_t delta[2];
        const int64_t base = dev(valence(u) - 1) - dev(valence(u)) + dev(valence(v) - 1) - dev(valence(v));
        delta[0] = base + dev(valence(a) + 1) - dev(valence(a)) + dev(valence(c) + 1) - dev(valence(c));
        delta[1] = base + dev(valence(b) + 1) - dev(valence(b)) + dev(valence(d) + 1) - dev(valence(d));
        const int first = delta[1] < delta[0] ? 1 : 0;
        for (int o : {first, 1 - first}) {
            if (delta[o] > max_delta) continue;
            const auto [x, y] = rotated_diagonal(h, o);
            if (is_edge(x, y) || share_face(x, y, {f1, f2})) continue;
            const auto [n1, n2] = rotated_quads(h, o);
            const Region before = measure({q1, q2});
            if (!acceptable(before, {n1, n2})) continue;
            last_ = {f1, f2, q1, q2};
            last_delta_ = delta[o];
            set_face(f1, n1);
            set_face(f2, n2);
            return true;
        }
        return false;
    }

    Mesh& m_;
    const SampleSurface& surface_;
    std::vector<Box3>& bounds_;
    const SingularityOptions& options_;
    std::unique_ptr<NearestNeighbors> oriented_;  // the oriented samples (options.oriented), or none
    double sign_ = 1.0;                           // turns their normals to the quads' side
    bool folded_first_ = true;
    mutable std::vector<uint32_t> knn_idx_;
    mutable std::vector<double> knn_d2_;
    std::vector<uint8_t> face_alive_;
    std::vector<std::vector<int32_t>> vf_;
    double face_cell_;  // the face grid's cell: twice the input's mean edge
    FaceGrid faces_;    // the alive faces, for the intersection test
    int64_t alive_faces_ = 0;
    Rotation last_;
    int64_t last_delta_ = 0;
};

}  // namespace

int64_t valence_deviation(const Mesh& mesh) {
    std::vector<int64_t> valence(mesh.vertices.size(), 0);
    for (const Quad& q : mesh.quads)
        for (int32_t v : q) ++valence[size_t(v)];
    int64_t sum = 0;
    for (int64_t v : valence) sum += dev(v);
    return sum;
}

SingularityStats reduce_singularities(Mesh& mesh, const SampleSurface& surface, std::vector<Box3>& bounds,
                                      const SingularityOptions& options, Progress* progress) {
    if (options.reference_neighbors < 1) throw InvalidInput("reduce_singularities: reference_neighbors must be at least 1");
    SingularityStats stats;
    stats.deviation_before = stats.deviation_after = valence_deviation(mesh);
    if (mesh.quads.size() <= 6) return stats;
    const MeshCheck check_before = check_mesh(mesh);
    const Mesh original = mesh;
    const std::vector<Box3> original_bounds = bounds;
    stats.faces_before = int64_t(mesh.quads.size());
    {
        Editor editor(mesh, surface, bounds, options);
        stats.folded_before = editor.folded_count();
        const bool local_folds = double(stats.folded_before) <= kFoldedFirstMostShare * double(stats.faces_before);
        editor.collapse_folded_first(local_folds);
        // Helpful operations first; then the cheapest collapses down to the target; then
        // rotations again around what those collapses changed.
        for (int phase = 0; phase < 2; ++phase) {
            for (int pass = 0; pass < options.max_passes; ++pass) {
                ++stats.passes;
                int64_t applied = editor.sweep(stats);
                if (applied == 0) applied = editor.lookahead(stats);
                if (progress) progress->update(0.5 * (phase + double(pass + 1) / double(options.max_passes)));
                if (applied == 0) break;
            }
            if (options.target_faces <= 0 || editor.faces() <= options.target_faces) break;
            editor.simplify_to(std::max<int64_t>(6, options.target_faces), stats);
        }
        // Doublets left: retiled, then the face count restored (all undone if it cannot be). Not on
        // a base too coarse for the shape (the hippo at 248 faces, quality preset: valence 4 91.2%
        // to 90.0% and bad corners 0.8% to 1.2% with the retiling; the clean clouds' figures are
        // the same with this rule and without it).
        const int32_t vertices = int32_t(mesh.vertices.size());
        bool doublets = false;
        for (int32_t v = 0; v < vertices && local_folds; ++v) doublets |= editor.valence(v) == 2;
        if (doublets) {
            const SingularityStats plain = stats;
            auto undo = editor.state();
            int64_t retiled = 0;
            for (int32_t v = 0; v < vertices; ++v) retiled += editor.retile_doublet(v) > 0;
            stats.doublets += retiled;
            if (options.target_faces > 0 && !editor.simplify_to(std::max<int64_t>(6, options.target_faces), stats)) {
                editor.restore(std::move(undo));
                stats = plain;
            }
        }
        stats.folded_after = editor.folded_count();
        editor.compact();
    }
    const MeshCheck check_after = check_mesh(mesh);
    if (!same_topology(check_before, check_after)) {  // the link conditions should make this impossible
        mesh = original;
        bounds = original_bounds;
        stats.reverted = true;
        stats.folded_after = stats.folded_before;
    }
    stats.deviation_after = valence_deviation(mesh);
    stats.faces_after = int64_t(mesh.quads.size());
    return stats;
}

}  // namespace scanquad
