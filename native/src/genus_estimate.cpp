#include "genus_estimate.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

namespace scanquad {
namespace {

struct Grid {
    int64_t nx = 0, ny = 0, nz = 0;
    std::vector<uint8_t> cells;
    int64_t at(int64_t x, int64_t y, int64_t z) const { return (z * ny + y) * nx + x; }
    bool inside(int64_t x, int64_t y, int64_t z) const {
        return x >= 0 && y >= 0 && z >= 0 && x < nx && y < ny && z < nz;
    }
    bool full(int64_t x, int64_t y, int64_t z) const { return inside(x, y, z) && cells[size_t(at(x, y, z))]; }
};

// Components of the cells equal to `value`, 26-connected (value 1) or 6-connected (value 0).
int64_t count_components(const Grid& g, uint8_t value) {
    std::vector<uint8_t> seen(g.cells.size(), 0);
    std::vector<int64_t> stack;
    int64_t count = 0;
    const bool full = value != 0;
    for (int64_t start = 0; start < int64_t(g.cells.size()); ++start) {
        if (g.cells[size_t(start)] != value || seen[size_t(start)]) continue;
        ++count;
        seen[size_t(start)] = 1;
        stack.assign(1, start);
        while (!stack.empty()) {
            const int64_t c = stack.back();
            stack.pop_back();
            const int64_t x = c % g.nx, y = (c / g.nx) % g.ny, z = c / (g.nx * g.ny);
            for (int64_t dz = -1; dz <= 1; ++dz)
                for (int64_t dy = -1; dy <= 1; ++dy)
                    for (int64_t dx = -1; dx <= 1; ++dx) {
                        if (!full && std::abs(dx) + std::abs(dy) + std::abs(dz) != 1) continue;
                        const int64_t X = x + dx, Y = y + dy, Z = z + dz;
                        if (!g.inside(X, Y, Z)) continue;
                        const int64_t o = g.at(X, Y, Z);
                        if (g.cells[size_t(o)] != value || seen[size_t(o)]) continue;
                        seen[size_t(o)] = 1;
                        stack.push_back(o);
                    }
        }
    }
    return count;
}

// Euler characteristic of the union of the full cells as closed unit cubes: each of the 27 faces
// of every cube (itself, 6 squares, 12 edges, 8 corners) is counted once, by the full cube of the
// smallest index among the cubes that share it, with sign (-1)^dimension.
int64_t euler_characteristic(const Grid& g) {
    int64_t chi = 0;
    for (int64_t z = 0; z < g.nz; ++z)
        for (int64_t y = 0; y < g.ny; ++y)
            for (int64_t x = 0; x < g.nx; ++x) {
                if (!g.cells[size_t(g.at(x, y, z))]) continue;
                const int64_t self = g.at(x, y, z);
                for (int oz = 0; oz < 3; ++oz)
                    for (int oy = 0; oy < 3; ++oy)
                        for (int ox = 0; ox < 3; ++ox) {
                            // Per axis: 2 = the face spans the cube, 0 / 1 = it lies on the low / high side.
                            const std::array<int, 3> o{ox, oy, oz};
                            int dim = 0;
                            bool owner = true;
                            std::array<int64_t, 3> lo{}, hi{};
                            const std::array<int64_t, 3> p{x, y, z};
                            for (int a = 0; a < 3; ++a) {
                                if (o[size_t(a)] == 2) {
                                    ++dim;
                                    lo[size_t(a)] = hi[size_t(a)] = p[size_t(a)];
                                } else {
                                    lo[size_t(a)] = p[size_t(a)] + o[size_t(a)] - 1;
                                    hi[size_t(a)] = lo[size_t(a)] + 1;
                                }
                            }
                            for (int64_t Z = lo[2]; Z <= hi[2] && owner; ++Z)
                                for (int64_t Y = lo[1]; Y <= hi[1] && owner; ++Y)
                                    for (int64_t X = lo[0]; X <= hi[0] && owner; ++X)
                                        if (g.full(X, Y, Z) && g.at(X, Y, Z) < self) owner = false;
                            if (owner) chi += (dim % 2 == 0) ? 1 : -1;
                        }
            }
    return chi;
}

}  // namespace

GenusEstimate estimate_genus(const std::vector<Vec3f>& all, double spacing, const GenusEstimateOptions& options) {
    GenusEstimate out;
    if (all.empty() || !(spacing > 0.0)) return out;
    // Large clouds: an even stride; on a surface the spacing grows with the square root of it.
    const size_t stride = std::max<size_t>(1, all.size() / size_t(std::max<int64_t>(1, options.max_points)));
    std::vector<Vec3f> thinned;
    if (stride > 1)
        for (size_t i = 0; i < all.size(); i += stride) thinned.push_back(all[i]);
    const std::vector<Vec3f>& points = stride > 1 ? thinned : all;
    const double step = spacing * std::sqrt(double(stride));
    Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
    for (const Vec3f& p : points) {
        lo = lo.cwiseMin(p.cast<double>());
        hi = hi.cwiseMax(p.cast<double>());
    }
    const double extent = (hi - lo).maxCoeff();
    for (double scale : options.scales) {
        // Two voxels of margin: one for the thickening, one so that the outside is connected.
        const double voxel = std::max(scale * step, extent / double(std::max(8, options.max_cells) - 4));
        if (!(voxel > 0.0)) break;
        Grid g;
        g.nx = int64_t(std::floor((hi.x() - lo.x()) / voxel)) + 5;
        g.ny = int64_t(std::floor((hi.y() - lo.y()) / voxel)) + 5;
        g.nz = int64_t(std::floor((hi.z() - lo.z()) / voxel)) + 5;
        std::vector<uint8_t> hit(size_t(g.nx * g.ny * g.nz), 0);
        for (const Vec3f& p : points) {
            const Vec3 q = (p.cast<double>() - lo) / voxel;
            hit[size_t(g.at(int64_t(q.x()) + 2, int64_t(q.y()) + 2, int64_t(q.z()) + 2))] = 1;
        }
        g.cells.assign(hit.size(), 0);  // thickened by one voxel (26-neighbourhood): closes pinholes
        for (int64_t z = 1; z + 1 < g.nz; ++z)
            for (int64_t y = 1; y + 1 < g.ny; ++y)
                for (int64_t x = 1; x + 1 < g.nx; ++x) {
                    if (!hit[size_t(g.at(x, y, z))]) continue;
                    for (int64_t dz = -1; dz <= 1; ++dz)
                        for (int64_t dy = -1; dy <= 1; ++dy)
                            for (int64_t dx = -1; dx <= 1; ++dx) g.cells[size_t(g.at(x + dx, y + dy, z + dz))] = 1;
                }
        hit.clear();
        hit.shrink_to_fit();
        out.voxel = voxel;
        out.euler = euler_characteristic(g);
        out.b0 = count_components(g, 1);
        out.b2 = count_components(g, 0) - 1;  // the outside is one of them
        out.b1 = out.b0 + out.b2 - out.euler;
        // Exactly one cavity per part: extra pockets mean a doubled or noisy shell, whose tunnels
        // may be the noise's; such a scale is not trusted.
        if (out.b2 == out.b0 && out.b1 >= 0 && out.b1 % 2 == 0) {
            out.genus = out.b1 / 2;
            return out;
        }
    }
    out.genus = -1;
    return out;
}

}  // namespace scanquad
