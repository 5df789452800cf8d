#pragma once
// Spatial indexes of a mesh that changes: ids at points in cubic cells (CellGrid), and on it the
// faces of a quad mesh for local intersection tests while a stage edits the mesh (FaceGrid): the
// fill-up asks whether a quad it would add meets a face, the singularity reduction whether an
// operation's new quads do (issue 23: self-intersections refused as folds are).
#include "types.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <unordered_map>
#include <vector>

namespace scanquad {

// Ids at points in cubic cells, for radius queries while the mesh grows. Each id lives in one
// cell at a time: inserting it again moves it, erasing drops it; the stale entries left behind are
// dropped when their cell is next visited.
class CellGrid {
public:
    explicit CellGrid(double cell = 1.0) : cell_(cell > 0.0 ? cell : 1.0) {}
    void insert(const Vec3& p, int32_t id) {
        const uint64_t k = key(coord(p)) + 1;  // 0: in no cell
        if (size_t(id) >= where_.size()) where_.resize(size_t(id) + 1, 0);
        if (where_[size_t(id)] == k) return;
        where_[size_t(id)] = k;
        cells_[k - 1].push_back(id);
    }
    void erase(int32_t id) {
        if (size_t(id) < where_.size()) where_[size_t(id)] = 0;
    }
    //! The ids in cells within `radius` of p, each once, in a fixed order (cell by cell, then in
    //! the order they entered their cell).
    //! When the radius spans far more cells than are filled (a radius many cells wide, from a
    //! pathological cloud), every filled cell is visited instead, in key order: a superset.
    void near(const Vec3& p, double radius, std::vector<int32_t>& out) {
        out.clear();
        const auto lo = coord(p - Vec3::Constant(radius)), hi = coord(p + Vec3::Constant(radius));
        double span = 1.0;
        for (int i = 0; i < 3; ++i) span *= double(hi[size_t(i)]) - double(lo[size_t(i)]) + 1.0;
        if (!(span <= std::max(4096.0, 4.0 * double(cells_.size())))) {
            std::vector<uint64_t> keys;
            keys.reserve(cells_.size());
            for (const auto& cell : cells_) keys.push_back(cell.first);
            std::sort(keys.begin(), keys.end());
            for (uint64_t k : keys) collect(k, cells_.find(k)->second, out);
            return;
        }
        for (int64_t x = lo[0]; x <= hi[0]; ++x)
            for (int64_t y = lo[1]; y <= hi[1]; ++y)
                for (int64_t z = lo[2]; z <= hi[2]; ++z) {
                    const uint64_t k = key({x, y, z});
                    const auto it = cells_.find(k);
                    if (it != cells_.end()) collect(k, it->second, out);
                }
    }

private:
    // Appends the ids still in cell k, dropping its stale entries.
    void collect(uint64_t k, std::vector<int32_t>& ids, std::vector<int32_t>& out) const {
        size_t kept = 0;
        for (int32_t id : ids)
            if (where_[size_t(id)] == k + 1) ids[kept++] = id;
        ids.resize(kept);
        out.insert(out.end(), ids.begin(), ids.end());
    }

    std::array<int64_t, 3> coord(const Vec3& p) const {
        return {index(p.x()), index(p.y()), index(p.z())};
    }
    // Clamped (NaN to the low end): a cell far smaller than the coordinates would overflow the
    // cast. The keys wrap at 2^21 cells anyway, and the callers test the distances.
    int64_t index(double x) const {
        constexpr int64_t far = int64_t(1) << 40;
        const double i = std::floor(x / cell_);
        if (!(i >= -double(far))) return -far;
        return i <= double(far) ? int64_t(i) : far;
    }
    static uint64_t key(const std::array<int64_t, 3>& c) {
        const uint64_t m = (uint64_t(1) << 21) - 1;
        return (uint64_t(c[0]) & m) | ((uint64_t(c[1]) & m) << 21) | ((uint64_t(c[2]) & m) << 42);
    }
    double cell_;
    std::unordered_map<uint64_t, std::vector<int32_t>> cells_;
    std::vector<uint64_t> where_;  // cell key + 1 of each id, 0: none
};

//! The faces of a quad mesh in cubic cells, each face in every cell its bounding box overlaps, so
//! that a query finds every face whose triangles may meet a given quad however large either is.
//! The mesh (its vertices and quads) must outlive the grid; faces moved or replaced are indexed
//! again with update(), removed ones with remove().
class FaceGrid {
public:
    FaceGrid() = default;
    FaceGrid(const Mesh& mesh, double cell);
    void update(int32_t f);
    void remove(int32_t f);
    //! Whether the quad q (corners in `mesh`'s vertices, split along its 0-2 diagonal) meets an
    //! indexed face that shares no vertex with it, other than `skip` (its own index, or -1).
    bool meets(const Quad& q, int32_t skip = -1) const;
    //! The indexed faces whose centres lie within `radius` of p, in no particular order.
    void centres_near(const Vec3& p, double radius, std::vector<int32_t>& out) const;

private:
    using Cell = std::array<int64_t, 3>;
    struct Span {
        Cell lo{}, hi{};
        bool indexed = false, big = false;
    };
    Cell coord(const Vec3& p) const;
    static uint64_t key(const Cell& c);
    static double cells_in(const Cell& lo, const Cell& hi);
    // The indexed faces whose boxes may overlap the box [lo, hi], each once, into near_.
    void collect(const Vec3& lo, const Vec3& hi) const;

    const Mesh* mesh_ = nullptr;
    double cell_ = 1.0;
    std::unordered_map<uint64_t, std::vector<int32_t>> cells_;
    std::vector<Span> spans_;   // per face: the cells it is in
    std::vector<int32_t> big_;  // faces over more than kMostCells cells: every query visits them
    mutable std::vector<uint32_t> seen_;
    mutable uint32_t query_ = 0;
    mutable std::vector<int32_t> near_;
};

}  // namespace scanquad
