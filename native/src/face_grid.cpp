#include "face_grid.h"

#include "triangle_intersection.h"

#include <Eigen/Geometry>

namespace scanquad {

namespace {

Vec3 centre_of(const Mesh& m, const Quad& q) {
    return 0.25 * (m.vertices[size_t(q[0])] + m.vertices[size_t(q[1])] + m.vertices[size_t(q[2])] + m.vertices[size_t(q[3])]);
}

}  // namespace

// A face in more cells than this (a cell far smaller than the faces) is visited by every query.
constexpr double kMostCells = 64.0;

FaceGrid::FaceGrid(const Mesh& mesh, double cell) : mesh_(&mesh), cell_(cell > 0.0 && std::isfinite(cell) ? cell : 1.0) {
    for (size_t f = 0; f < mesh.quads.size(); ++f) update(int32_t(f));
}

// Clamped (NaN to the low end) as CellGrid's; the keys wrap at 2^21 cells, which only adds
// candidates that the exact tests then drop.
FaceGrid::Cell FaceGrid::coord(const Vec3& p) const {
    constexpr int64_t far = int64_t(1) << 40;
    Cell c{};
    for (int i = 0; i < 3; ++i) {
        const double x = std::floor(p[i] / cell_);
        c[size_t(i)] = !(x >= -double(far)) ? -far : x <= double(far) ? int64_t(x) : far;
    }
    return c;
}

uint64_t FaceGrid::key(const Cell& c) {
    const uint64_t m = (uint64_t(1) << 21) - 1;
    return (uint64_t(c[0]) & m) | ((uint64_t(c[1]) & m) << 21) | ((uint64_t(c[2]) & m) << 42);
}

double FaceGrid::cells_in(const Cell& lo, const Cell& hi) {
    double n = 1.0;
    for (int i = 0; i < 3; ++i) n *= double(hi[size_t(i)]) - double(lo[size_t(i)]) + 1.0;
    return n;
}

void FaceGrid::remove(int32_t f) {
    if (size_t(f) >= spans_.size() || !spans_[size_t(f)].indexed) return;
    Span& s = spans_[size_t(f)];
    const auto drop = [f](std::vector<int32_t>& ids) {
        const auto it = std::find(ids.begin(), ids.end(), f);
        if (it == ids.end()) return;
        *it = ids.back();
        ids.pop_back();
    };
    if (s.big) {
        drop(big_);
    } else {
        for (int64_t x = s.lo[0]; x <= s.hi[0]; ++x)
            for (int64_t y = s.lo[1]; y <= s.hi[1]; ++y)
                for (int64_t z = s.lo[2]; z <= s.hi[2]; ++z) {
                    const auto it = cells_.find(key({x, y, z}));
                    if (it != cells_.end()) drop(it->second);
                }
    }
    s.indexed = false;
}

void FaceGrid::update(int32_t f) {
    remove(f);
    if (size_t(f) >= spans_.size()) spans_.resize(size_t(f) + 1);
    const Quad& q = mesh_->quads[size_t(f)];
    Vec3 lo = mesh_->vertices[size_t(q[0])], hi = lo;
    for (int32_t v : q) {
        lo = lo.cwiseMin(mesh_->vertices[size_t(v)]);
        hi = hi.cwiseMax(mesh_->vertices[size_t(v)]);
    }
    Span& s = spans_[size_t(f)];
    s.lo = coord(lo);
    s.hi = coord(hi);
    s.indexed = true;
    s.big = !(cells_in(s.lo, s.hi) <= kMostCells);
    if (s.big) {
        big_.push_back(f);
        return;
    }
    for (int64_t x = s.lo[0]; x <= s.hi[0]; ++x)
        for (int64_t y = s.lo[1]; y <= s.hi[1]; ++y)
            for (int64_t z = s.lo[2]; z <= s.hi[2]; ++z) cells_[key({x, y, z})].push_back(f);
}

void FaceGrid::collect(const Vec3& lo, const Vec3& hi) const {
    near_.clear();
    if (seen_.size() < spans_.size()) seen_.resize(spans_.size(), 0);
    if (++query_ == 0) {  // the stamps wrapped: start afresh
        std::fill(seen_.begin(), seen_.end(), 0);
        query_ = 1;
    }
    const auto take = [&](int32_t f) {
        if (seen_[size_t(f)] == query_) return;
        seen_[size_t(f)] = query_;
        near_.push_back(f);
    };
    for (int32_t f : big_) take(f);
    const Cell a = coord(lo), b = coord(hi);
    if (!(cells_in(a, b) <= std::max(kMostCells, double(cells_.size())))) {  // a query larger than the grid
        for (size_t f = 0; f < spans_.size(); ++f)
            if (spans_[f].indexed) take(int32_t(f));
        return;
    }
    for (int64_t x = a[0]; x <= b[0]; ++x)
        for (int64_t y = a[1]; y <= b[1]; ++y)
            for (int64_t z = a[2]; z <= b[2]; ++z) {
                const auto it = cells_.find(key({x, y, z}));
                if (it == cells_.end()) continue;
                for (int32_t f : it->second) take(f);
            }
}

void FaceGrid::centres_near(const Vec3& p, double radius, std::vector<int32_t>& out) const {
    collect(p - Vec3::Constant(radius), p + Vec3::Constant(radius));
    out.clear();
    for (int32_t f : near_)
        if ((centre_of(*mesh_, mesh_->quads[size_t(f)]) - p).squaredNorm() <= radius * radius) out.push_back(f);
}

bool FaceGrid::meets(const Quad& q, int32_t skip) const {
    const std::vector<Vec3>& v = mesh_->vertices;
    Vec3 lo = v[size_t(q[0])], hi = lo;
    for (int32_t u : q) {
        lo = lo.cwiseMin(v[size_t(u)]);
        hi = hi.cwiseMax(v[size_t(u)]);
    }
    collect(lo, hi);
    // Each quad as its triangles 0-1-2 and 0-2-3; the exact test only for triangles whose boxes
    // overlap (the box test is exact too: it compares coordinates).
    struct Triangle {
        const Vec3 *a, *b, *c;
        Eigen::AlignedBox<double, 3> box;
        int axis;
    };
    const auto triangle = [&](const Quad& g, int k) {
        Triangle t{&v[size_t(g[0])], &v[size_t(g[size_t(k + 1)])], &v[size_t(g[size_t(k + 2)])], {}, -2};
        t.box.extend(*t.a).extend(*t.b).extend(*t.c);
        return t;
    };
    Triangle mine[2] = {triangle(q, 0), triangle(q, 1)};
    for (int32_t f : near_) {
        if (f == skip) continue;
        const Quad& g = mesh_->quads[size_t(f)];
        bool shared = false;
        for (int32_t u : q)
            for (int32_t w : g) shared = shared || u == w;
        if (shared) continue;
        for (int k = 0; k < 2; ++k) {
            Triangle other = triangle(g, k);
            for (Triangle& t : mine) {
                if (!t.box.intersects(other.box)) continue;
                if (t.axis == -2) t.axis = projection_axis(*t.a, *t.b, *t.c);
                if (other.axis == -2) other.axis = projection_axis(*other.a, *other.b, *other.c);
                if (t.axis >= 0 && other.axis >= 0 && triangles_meet(*t.a, *t.b, *t.c, t.axis, *other.a, *other.b, *other.c, other.axis))
                    return true;
            }
        }
    }
    return false;
}

}  // namespace scanquad
