#include "genus_estimate.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace scanquad {
namespace {

struct Grid {
    int64_t nx = 0, ny = 0, nz = 0;
    std::vector<uint8_t> cells;
    int64_t at(int64_t x, int64_t y, int64_t z) const { return (z * ny + y) * nx + x; }
};

constexpr uint8_t kShell = 1, kCavity = 2;  // cell values; 0: outside

// Marks the empty cells the outside does not reach (6-connected from cell 0, which the margin
// keeps empty) as kCavity; returns how many 6-connected cavities there are.
int64_t fill_cavities(Grid& g) {
    const int64_t n = int64_t(g.cells.size());
    std::vector<uint8_t> outside(g.cells.size(), 0);
    std::vector<int64_t> stack;
    // Offsets of the 6 neighbours. Cells on the grid's faces are empty (the margin), so an offset
    // that wraps to the next row joins two empty cells of the outside and changes nothing.
    const int64_t step[6] = {-1, 1, -g.nx, g.nx, -g.nx * g.ny, g.nx * g.ny};
    const auto flood = [&](int64_t start, std::vector<uint8_t>& mark) {
        mark[size_t(start)] = 1;
        stack.assign(1, start);
        while (!stack.empty()) {
            const int64_t c = stack.back();
            stack.pop_back();
            for (const int64_t d : step) {
                const int64_t o = c + d;
                if (o < 0 || o >= n || g.cells[size_t(o)] || mark[size_t(o)]) continue;
                mark[size_t(o)] = 1;
                stack.push_back(o);
            }
        }
    };
    flood(0, outside);
    std::vector<uint8_t> reached = outside;
    int64_t cavities = 0;
    for (int64_t c = 0; c < n; ++c) {
        if (g.cells[size_t(c)] || reached[size_t(c)]) continue;
        ++cavities;
        flood(c, reached);
    }
    for (int64_t c = 0; c < n; ++c)
        if (!g.cells[size_t(c)] && !outside[size_t(c)]) g.cells[size_t(c)] = kCavity;
    return cavities;
}

// Dilates (grow) or erodes the non-empty cells of g by a cube of radius r, one axis at a time (a
// sliding count along each line); a grown cell becomes kShell, an eroded one empty.
void morph(Grid& g, int64_t r, bool grow) {
    if (r <= 0) return;
    const int64_t n[3] = {g.nx, g.ny, g.nz}, stride[3] = {1, g.nx, g.nx * g.ny};
    std::vector<uint8_t> line;
    for (int axis = 0; axis < 3; ++axis) {
        const int64_t len = n[axis], st = stride[axis];
        const int u = (axis + 1) % 3, v = (axis + 2) % 3;  // the other two axes span the lines' starts
        line.resize(size_t(len));
        for (int64_t j = 0; j < n[v]; ++j)
            for (int64_t i = 0; i < n[u]; ++i) {
                const int64_t start = i * stride[u] + j * stride[v];
                for (int64_t k = 0; k < len; ++k) line[size_t(k)] = g.cells[size_t(start + k * st)] != 0;
                int64_t count = 0;  // of non-empty cells in [k - r, k + r]
                for (int64_t k = 0; k < std::min(r, len); ++k) count += line[size_t(k)];
                for (int64_t k = 0; k < len; ++k) {
                    if (k + r < len) count += line[size_t(k + r)];
                    if (k - r - 1 >= 0) count -= line[size_t(k - r - 1)];
                    const int64_t window = std::min(len - 1, k + r) - std::max<int64_t>(0, k - r) + 1;
                    uint8_t& c = g.cells[size_t(start + k * st)];
                    if (grow && count > 0 && !c) c = kShell;
                    if (!grow && count < window) c = 0;
                }
            }
    }
}

// The 26-connected parts of the non-empty cells (shell and cavity): how many there are, and into
// `closed` whether each holds a cavity cell.
int64_t count_parts(const Grid& g, std::vector<uint8_t>& closed) {
    std::vector<uint8_t> seen(g.cells.size(), 0);
    // Offsets of the 26 neighbours: non-empty cells lie two cells or more inside the grid (the
    // margin), so their neighbours are cells of the grid.
    std::vector<int64_t> step;
    for (int64_t dz = -1; dz <= 1; ++dz)
        for (int64_t dy = -1; dy <= 1; ++dy)
            for (int64_t dx = -1; dx <= 1; ++dx)
                if (dx || dy || dz) step.push_back((dz * g.ny + dy) * g.nx + dx);
    std::vector<int64_t> stack;
    closed.clear();
    for (int64_t start = 0; start < int64_t(g.cells.size()); ++start) {
        if (!g.cells[size_t(start)] || seen[size_t(start)]) continue;
        bool cavity = false;
        seen[size_t(start)] = 1;
        stack.assign(1, start);
        while (!stack.empty()) {
            const int64_t c = stack.back();
            stack.pop_back();
            cavity = cavity || g.cells[size_t(c)] == kCavity;
            for (const int64_t d : step) {
                const int64_t o = c + d;
                if (!g.cells[size_t(o)] || seen[size_t(o)]) continue;
                seen[size_t(o)] = 1;
                stack.push_back(o);
            }
        }
        closed.push_back(cavity);
    }
    return int64_t(closed.size());
}

// Euler characteristic of the union of the non-empty cells as closed unit cubes: corners - edges
// + squares - cubes of the cubical complex, each present when a cube it bounds is. Each is
// counted at the cell of the highest index among the cubes about it; cells on the grid's faces
// are empty (the margin), so the offsets never reach a non-empty cell across a wrap.
int64_t euler_characteristic(const Grid& g) {
    const int64_t n = int64_t(g.cells.size()), sx = 1, sy = g.nx, sz = g.nx * g.ny;
    const auto full = [&](int64_t c) { return c >= 0 && g.cells[size_t(c)] != 0; };
    int64_t corners = 0, edges = 0, squares = 0, cubes = 0;
    for (int64_t c = 0; c < n; ++c) {
        const bool f[8] = {full(c), full(c - sx), full(c - sy), full(c - sx - sy),
                           full(c - sz), full(c - sx - sz), full(c - sy - sz), full(c - sx - sy - sz)};
        cubes += f[0];
        squares += (f[0] || f[1]) + (f[0] || f[2]) + (f[0] || f[4]);  // normal to x, y, z
        edges += (f[0] || f[2] || f[4] || f[6]) + (f[0] || f[1] || f[4] || f[5]) + (f[0] || f[1] || f[2] || f[3]);  // along x, y, z
        corners += f[0] || f[1] || f[2] || f[3] || f[4] || f[5] || f[6] || f[7];
    }
    return corners - edges + squares - cubes;
}

// The estimate at one voxel size: genus -1 when the scale is not trusted.
GenusEstimate estimate_at(const std::vector<Vec3f>& points, const Vec3& lo, const Vec3& hi, double voxel, int64_t close,
                          int64_t margin) {
    GenusEstimate out;
    Grid g;
    g.nx = int64_t(std::floor((hi.x() - lo.x()) / voxel)) + 1 + 2 * margin;
    g.ny = int64_t(std::floor((hi.y() - lo.y()) / voxel)) + 1 + 2 * margin;
    g.nz = int64_t(std::floor((hi.z() - lo.z()) / voxel)) + 1 + 2 * margin;
    g.cells.assign(size_t(g.nx * g.ny * g.nz), 0);
    for (const Vec3f& p : points) {
        const Vec3 q = (p.cast<double>() - lo) / voxel;
        g.cells[size_t(g.at(int64_t(q.x()) + margin, int64_t(q.y()) + margin, int64_t(q.z()) + margin))] = kShell;
    }
    // Thickened by 1 + `closing` voxels (a cube about each hit): closes the sampling's pinholes.
    morph(g, 1 + close, true);
    // The solid the shell bounds: the shell and its cavities (the empty voxels the outside,
    // 6-connected from the corner, does not reach). Its genus is the surface's, however many
    // cavities thin parts split the inside into, since a thin part only fills the solid in.
    const int64_t cavities = fill_cavities(g);
    // Then eroded by `closing` voxels: tunnels that narrow thickening alone would leave (the noise
    // of a real scan lets the outside through the shell and out again) stay shut, and since the
    // erosion is less than the thickening, the solid still holds every voxel of the samples.
    morph(g, close, false);
    std::vector<uint8_t> closed;
    out.voxel = voxel;
    out.euler = euler_characteristic(g);
    out.b0 = count_parts(g, closed);
    out.b2 = cavities;
    out.b1 = out.b0 - out.euler;  // the filled solid's complement is connected: b2 = 0
    // Every part must enclose a cavity: a part that does not is an open sheet (a scan with
    // holes at this scale), whose tunnels are the holes'; such a scale is not trusted.
    const bool all_closed = std::all_of(closed.begin(), closed.end(), [](uint8_t c) { return c != 0; });
    out.genus = all_closed && out.b1 >= 0 ? out.b1 : -1;
    return out;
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
    // Margin: the thickening, and two empty layers (the outside is connected; no offset wraps).
    const int64_t close = std::max(0, options.closing), margin = close + 3;
    const double finest = extent / double(std::max(8, options.max_cells) - 2 * margin);
    for (double scale : options.scales) {
        // A scan's noise can open or shut a tunnel at one voxel size and not at the next: the
        // estimate is the median of the trusted ones at the jittered sizes (the lower of two), and
        // a scale with fewer than two trusted (or its only size untrusted) is passed over.
        std::vector<GenusEstimate> found;
        std::vector<double> sizes;
        for (double j : options.jitter) {
            const double voxel = std::max(scale * j * step, finest);
            if (!(voxel > 0.0) || !std::isfinite(voxel)) continue;
            if (std::find(sizes.begin(), sizes.end(), voxel) != sizes.end()) continue;  // clamped to the same size
            sizes.push_back(voxel);
            out = estimate_at(points, lo, hi, voxel, close, margin);
            // A part thinner than the closing's thickening fills in whole (no cavity left, as a
            // sparse torus's tube does): then the plain thickening of one voxel decides, if it
            // finds the tunnels of that filled-in solid (a leaky scan's noise finds more).
            if (out.genus < 0 && close > 0) {
                const GenusEstimate plain = estimate_at(points, lo, hi, voxel, 0, margin);
                if (plain.genus >= 0 && plain.genus == out.b1) out = plain;
            }
            if (out.genus >= 0) found.push_back(out);
        }
        if (found.empty() || (found.size() < 2 && sizes.size() > 1)) continue;
        std::stable_sort(found.begin(), found.end(), [](const GenusEstimate& a, const GenusEstimate& b) { return a.genus < b.genus; });
        return found[(found.size() - 1) / 2];
    }
    out.genus = -1;
    return out;
}

}  // namespace scanquad
