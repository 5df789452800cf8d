#include "colors.h"

#include "exceptions.h"
#include "kdtree.h"
#include "parallel.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <string>

namespace scanquad {
namespace {

constexpr int kMaxNeighbors = 64;
constexpr int64_t kMaxBlocks = int64_t(1) << 22;  // blocks of 8^3 sample cells: 16 MiB of block ranks at most
constexpr int64_t kMaxVertexCells = int64_t(1) << 22;
constexpr std::ptrdiff_t kRowBlock = 1 << 16;       // rows per chunk of a pass over the samples
constexpr size_t kVertexBlock = 256;                // vertices per work item of a search
constexpr std::ptrdiff_t kThreadedRows = 200000;    // fewer rows: one thread
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kOffsetBits = 7;                      // a sample's offset in its cell: 1/128ths along each axis
constexpr uint32_t kOffsets = 1u << kOffsetBits, kOffsetMask = kOffsets - 1;
constexpr uint32_t kInfBits = 0x7f800000;          // the bits of a float infinity
// The search's first shell in first radii: with 1, 28% of the vertices at 1.4M points look
// further (the band and the noise leave fewer than 2k within it); with 1.2 the search took 7% less.
constexpr double kFirstShell = 1.2;

// ------------------------------------------------------------------------------ reading rows

template <typename T>
inline double value_at(const char* row, std::ptrdiff_t offset) {
    T v;
    std::memcpy(&v, row + offset, sizeof(T));
    return double(v);
}

inline bool point_at(const PointsView& view, std::ptrdiff_t i, Vec3& p) {
    const char* row = static_cast<const char*>(view.data) + i * view.row_stride;
    if (view.is_float32)
        p = Vec3(value_at<float>(row, 0), value_at<float>(row, view.col_stride), value_at<float>(row, 2 * view.col_stride));
    else
        p = Vec3(value_at<double>(row, 0), value_at<double>(row, view.col_stride), value_at<double>(row, 2 * view.col_stride));
    return std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z());
}

inline double channel_at(const ColorsView& c, std::ptrdiff_t i, int k) {
    const char* row = static_cast<const char*>(c.data) + i * c.row_stride;
    const std::ptrdiff_t at = k * c.col_stride;
    switch (c.type) {
        case ColorType::UInt8: return value_at<uint8_t>(row, at);
        case ColorType::UInt16: return value_at<uint16_t>(row, at);
        case ColorType::Float32: return value_at<float>(row, at);
        case ColorType::Float64: return value_at<double>(row, at);
    }
    return 0.0;
}

double full_scale(ColorType t) {
    switch (t) {
        case ColorType::UInt8: return 255.0;
        case ColorType::UInt16: return 65535.0;
        default: return 1.0;
    }
}

bool is_float(ColorType t) { return t == ColorType::Float32 || t == ColorType::Float64; }

// The first row of rows [b, e) whose point is finite and whose float colour is not in [0, 1]
// (a little rounding is allowed: it is clamped later), or -1.
std::ptrdiff_t first_bad_color(const PointsView& points, const ColorsView& colors, std::ptrdiff_t b, std::ptrdiff_t e) {
    Vec3 p;
    for (std::ptrdiff_t i = b; i < e; ++i) {
        if (!point_at(points, i, p)) continue;
        for (int k = 0; k < colors.channels; ++k) {
            const double c = channel_at(colors, i, k);
            if (!(c >= -1e-4 && c <= 1.0 + 1e-4)) return i;
        }
    }
    return -1;
}

// ------------------------------------------------------------------------------- the mesh side

struct MeshFrame {
    std::vector<Vec3> normals;           //!< #V unit, area-weighted, outward (zero if degenerate)
    std::vector<double> edge;            //!< #V mean length of the incident edges
    std::vector<int64_t> ring_start;     //!< #V+1 offsets into ring
    std::vector<int32_t> ring;           //!< edge neighbours of each vertex, sorted
    double area = 0.0;
};

MeshFrame mesh_frame(const Mesh& mesh) {
    const size_t nv = mesh.vertices.size();
    MeshFrame f;
    f.normals.assign(nv, Vec3::Zero());
    f.edge.assign(nv, 0.0);
    std::vector<int32_t> edges_at(nv, 0);
    std::vector<int64_t> degree(nv + 1, 0);
    const auto& v = mesh.vertices;
    for (const Quad& q : mesh.quads) {
        const Vec3 n = (v[size_t(q[2])] - v[size_t(q[0])]).cross(v[size_t(q[3])] - v[size_t(q[1])]);
        f.area += 0.5 * n.norm();
        for (int k = 0; k < 4; ++k) {
            const size_t a = size_t(q[size_t(k)]), b = size_t(q[size_t((k + 1) % 4)]);
            f.normals[a] += n;
            const double len = (v[a] - v[b]).norm();
            f.edge[a] += len, f.edge[b] += len;
            ++edges_at[a], ++edges_at[b];
            ++degree[a + 1], ++degree[b + 1];
        }
    }
    for (size_t i = 0; i < nv; ++i) {
        const double len = f.normals[i].norm();
        f.normals[i] = len > 0.0 ? Vec3(f.normals[i] / len) : Vec3::Zero();
        if (edges_at[i] > 0) f.edge[i] /= double(edges_at[i]);
    }
    // Edge neighbours: each edge listed from both ends (twice over a closed mesh), then sorted and unique.
    for (size_t i = 0; i < nv; ++i) degree[i + 1] += degree[i];
    std::vector<int32_t> all(static_cast<size_t>(degree[nv]));
    std::vector<int64_t> fill(degree.begin(), degree.end() - 1);
    for (const Quad& q : mesh.quads)
        for (int k = 0; k < 4; ++k) {
            const int32_t a = q[size_t(k)], b = q[size_t((k + 1) % 4)];
            all[size_t(fill[size_t(a)]++)] = b;
            all[size_t(fill[size_t(b)]++)] = a;
        }
    f.ring_start.assign(nv + 1, 0);
    f.ring.reserve(all.size() / 2);
    for (size_t i = 0; i < nv; ++i) {
        auto b = all.begin() + degree[i], e = all.begin() + degree[i + 1];
        std::sort(b, e);
        e = std::unique(b, e);
        f.ring.insert(f.ring.end(), b, e);
        f.ring_start[i + 1] = int64_t(f.ring.size());
    }
    return f;
}

bool are_neighbors(const MeshFrame& f, size_t a, int32_t b) {
    const auto* begin = f.ring.data() + f.ring_start[a];
    const auto* end = f.ring.data() + f.ring_start[a + 1];
    return std::binary_search(begin, end, b);
}

// A box of cubic cells.
struct Grid {
    Vec3 origin = Vec3::Zero();
    double cell = 1.0, inverse = 1.0;
    int64_t dims[3] = {1, 1, 1};

    int64_t cells() const { return dims[0] * dims[1] * dims[2]; }
    int64_t index(int64_t x, int64_t y, int64_t z) const { return (z * dims[1] + y) * dims[0] + x; }
    //! A cell coordinate in [0, n - 1]; NaN (a far or non-finite reach) goes to 0.
    static int64_t clamped(double c, int64_t n) { return !(c > 0.0) ? 0 : c >= double(n - 1) ? n - 1 : int64_t(c); }
    //! The cells of the box [p - r, p + r], clamped to the grid, as inclusive ranges per axis.
    void range(const Vec3& p, double r, int64_t lo[3], int64_t hi[3]) const {
        for (int a = 0; a < 3; ++a) {
            const double l = std::floor((p[a] - r - origin[a]) * inverse), h = std::floor((p[a] + r - origin[a]) * inverse);
            lo[a] = clamped(l, dims[a]);
            hi[a] = clamped(h, dims[a]);
        }
    }
    //! Squared distance from p to the cell (x, y, z).
    double distance2(const Vec3& p, int64_t x, int64_t y, int64_t z) const {
        const int64_t c[3] = {x, y, z};
        double d2 = 0.0;
        for (int a = 0; a < 3; ++a) {
            const double lo = origin[a] + double(c[a]) * cell, out = std::max({lo - p[a], p[a] - lo - cell, 0.0});
            d2 += out * out;
        }
        return d2;
    }
};

//! A grid over `box` grown by `margin`, of cells of at least `cell`, with at most `most` cells
//! and 2^24 along any axis.
Grid grid_around(const Eigen::AlignedBox3d& box, double margin, double cell, int64_t most) {
    Grid g;
    g.origin = box.min() - Vec3::Constant(margin);
    const Vec3 extent = box.sizes() + Vec3::Constant(2.0 * margin);
    const auto fit = [&] {
        double cells = 1.0;
        bool ok = true;
        for (int a = 0; a < 3; ++a) {
            const double n = std::floor(extent[a] / cell) + 1.0;
            ok = ok && n <= double(int64_t(1) << 24);
            g.dims[a] = int64_t(std::min(n, double(int64_t(1) << 24)));
            cells *= double(g.dims[a]);
        }
        return ok && cells <= double(most);
    };
    if (!(cell > 0.0) || !std::isfinite(cell)) cell = 1.0;
    // Coarser cells until the grid fits; a box that never fits (not finite) gets one cell.
    bool fits = fit();
    for (int k = 0; k < 4096 && !fits && cell < HUGE_VAL; ++k) {
        cell *= 1.25;
        fits = fit();
    }
    if (!fits) {
        for (int64_t& d : g.dims) d = 1;
        cell = HUGE_VAL;
    }
    g.cell = cell;
    g.inverse = 1.0 / cell;
    return g;
}

// The mesh's vertices in a grid (compressed rows: the vertices of cell c are order[start[c] ..
// start[c + 1])), and for each cell the cone of most of its normals (those within 60 degrees of
// their mean; folds of the mesh flip a few), the others listed apart.
struct VertexCells {
    Grid grid;
    std::vector<int32_t> start, order;
    std::vector<Vec3> axis;  //!< per cell: the mean direction of its normals
    //! Per cell: the sine of the half-angle of the cone about `axis` of its normals within 60
    //! degrees of it, or 2 when there are none (or the cell is empty).
    std::vector<double> sin;
    std::vector<int32_t> apart_start, apart;  //!< per cell: its other vertices
};

VertexCells vertex_cells(const std::vector<Vec3>& vertices, const std::vector<Vec3>& normals, double cell) {
    VertexCells vc;
    Eigen::AlignedBox3d box;
    for (const Vec3& p : vertices) box.extend(p);
    vc.grid = grid_around(box, 0.0, cell, std::min<int64_t>(kMaxVertexCells, std::max<int64_t>(64, 8 * int64_t(vertices.size()))));
    const size_t cells = size_t(vc.grid.cells());
    std::vector<int64_t> of(vertices.size());
    vc.start.assign(cells + 1, 0);
    vc.axis.assign(cells, Vec3::Zero());
    for (size_t i = 0; i < vertices.size(); ++i) {
        int64_t lo[3], hi[3];
        vc.grid.range(vertices[i], 0.0, lo, hi);  // the box holds every vertex
        of[i] = vc.grid.index(lo[0], lo[1], lo[2]);
        ++vc.start[size_t(of[i] + 1)];
        vc.axis[size_t(of[i])] += normals[i];
    }
    for (size_t c = 1; c < vc.start.size(); ++c) vc.start[c] += vc.start[c - 1];
    vc.order.resize(vertices.size());
    std::vector<int32_t> fill(vc.start.begin(), vc.start.end() - 1);
    for (size_t i = 0; i < vertices.size(); ++i) vc.order[size_t(fill[size_t(of[i])]++)] = int32_t(i);
    vc.sin.assign(cells, 2.0);
    vc.apart_start.assign(cells + 1, 0);
    for (size_t c = 0; c < cells; ++c) {
        const double len = vc.axis[c].norm();
        if (len > 0.0) vc.axis[c] /= len;
        double least = 1.0;
        bool any = false;
        for (int32_t k = vc.start[c]; k < vc.start[c + 1]; ++k) {
            const int32_t u = vc.order[size_t(k)];
            const double d = normals[size_t(u)].dot(vc.axis[c]);
            if (len > 0.0 && d >= 0.5) {
                least = std::min(least, d);
                any = true;
            } else {
                vc.apart.push_back(u);
            }
        }
        if (any) vc.sin[c] = std::sqrt(1.0 - least * least);
        vc.apart_start[c + 1] = int32_t(vc.apart.size());
    }
    return vc;
}

// The part of the normal line of vertex v that is its own: [lo, hi] along the normal, half-way
// to the nearest vertex facing the other way behind it and in front of it (within `reach` along
// the line and one mean edge length from it; edge neighbours are the same sheet). Where the cone
// of a cell lies within 90 degrees of v's normal, only the vertices listed apart can face away.
struct Band {
    double lo = -kInf, hi = kInf;
};

Band own_band(const Mesh& mesh, const MeshFrame& f, const VertexCells& vc, size_t v, double reach) {
    Band band;
    const Vec3& p = mesh.vertices[v];
    const Vec3& n = f.normals[v];
    if (n.isZero()) return band;
    const double side = f.edge[v];
    double behind = kInf, front = kInf;
    int64_t lo[3], hi[3];
    vc.grid.range(p, reach + side, lo, hi);
    for (int64_t z = lo[2]; z <= hi[2]; ++z)
        for (int64_t y = lo[1]; y <= hi[1]; ++y)
            for (int64_t x = lo[0]; x <= hi[0]; ++x) {
                const size_t c = size_t(vc.grid.index(x, y, z));
                // The cone within 90 degrees of n: the angle from n to its axis plus its half-angle
                // is below 90 degrees, i.e. cos(axis, n) > sin(half-angle).
                const bool cone = vc.axis[c].dot(n) > vc.sin[c];
                const int32_t* list = cone ? vc.apart.data() + vc.apart_start[c] : vc.order.data() + vc.start[c];
                const int32_t count = cone ? vc.apart_start[c + 1] - vc.apart_start[c] : vc.start[c + 1] - vc.start[c];
                for (int32_t k = 0; k < count; ++k) {
                    const int32_t u = list[k];
                    if (size_t(u) == v || !(f.normals[size_t(u)].dot(n) < 0.0)) continue;
                    const Vec3 w = mesh.vertices[size_t(u)] - p;
                    const double d = w.dot(n);
                    if (std::abs(d) >= reach || w.squaredNorm() - d * d > side * side) continue;
                    if (are_neighbors(f, v, u)) continue;
                    if (d < 0.0) behind = std::min(behind, -d);
                    else front = std::min(front, d);
                }
            }
    if (behind < kInf) band.lo = -0.5 * behind;
    if (front < kInf) band.hi = 0.5 * front;
    return band;
}

// ------------------------------------------------------------------------------ the sample side

inline int popcount(uint64_t x) {  // portable: the module is built for any x86-64
    x = x - ((x >> 1) & 0x5555555555555555ULL);
    x = (x & 0x3333333333333333ULL) + ((x >> 2) & 0x3333333333333333ULL);
    x = (x + (x >> 4)) & 0x0F0F0F0F0F0F0F0FULL;
    return int((x * 0x0101010101010101ULL) >> 56);
}

// Marked cells of a grid as bits, each 64-cell word with the number of marked cells before it,
// so that a marked cell has a dense index (its rank) and one cache line answers both.
struct MarkedCells {
    struct Word {
        uint64_t bits = 0, before = 0;
    };
    Grid grid;
    std::vector<Word> words;
    uint64_t count = 0;

    void mark(int64_t c) { words[size_t(c >> 6)].bits |= uint64_t(1) << (c & 63); }
    void finish() {
        for (Word& w : words) {
            w.before = count;
            count += uint64_t(popcount(w.bits));
        }
    }
    //! The rank of cell c, or -1 when it is not marked.
    int64_t rank(int64_t c) const {
        const Word& w = words[size_t(c >> 6)];
        const uint64_t bit = uint64_t(1) << (c & 63);
        if (!(w.bits & bit)) return -1;
        return int64_t(w.before) + popcount(w.bits & (bit - 1));
    }
};

// The samples near the mesh sorted by cell, in two levels (a radix sort): blocks of 8 x 8 x 8
// cells that lie within the reach of a vertex (marked, and ranked), then the cells of each block.
// Cell (x, y, z) of block rank b holds samples start[512 b + f] .. start[512 b + f + 1] - 1 with
// f = ((z % 8) * 8 + y % 8) * 8 + x % 8. A sample keeps its position as its offset in its cell,
// in 1/128ths of the cell along each axis (a fortieth of the first radius): the sort and the
// search are bound by memory traffic, so a sample takes 8 bytes.
struct SampleCells {
    struct Sample {
        uint32_t index;  //!< row
        uint32_t code;   //!< f << 21 | z << 14 | y << 7 | x, the offsets in 1/128ths of the cell
        int cell() const { return int(code >> (3 * kOffsetBits)); }
    };
    Grid cells;                   //!< the fine grid
    MarkedCells blocks;           //!< its blocks of 8^3 cells
    std::vector<int32_t> rank_of; //!< per block of the grid: its rank, or -1 (at most kMaxBlocks)
    std::vector<uint32_t> start;  //!< 512 #marked blocks + 1
    //! The sorted samples' codes and rows, apart (the search reads the codes of many, the rows of
    //! few), in one buffer: `index` points into `code`'s, after the codes.
    std::unique_ptr<uint32_t[]> code;
    const uint32_t* index = nullptr;

    static int64_t fine(int64_t x, int64_t y, int64_t z) { return ((z & 7) * 8 + (y & 7)) * 8 + (x & 7); }
};

constexpr uint32_t kNotListed = ~uint32_t(0);  // the block of a row the pass over the rows leaves out

// The k nearest samples offered.
struct Nearest {
    int kept = 0;
    //! Nearest first: the squared distance's bits above the row (a distance is never negative, so
    //! its bits order as it does), so that one comparison orders by distance, then by row; unused
    //! places hold ~0, past every distance.
    uint64_t key[kMaxNeighbors];

    static float as_float(uint32_t bits) {
        float d;
        std::memcpy(&d, &bits, 4);
        return d;
    }
    float d2(int j) const { return as_float(uint32_t(key[j] >> 32)); }
    uint32_t index(int j) const { return uint32_t(key[j]); }
    void clear(int k) { std::fill(key, key + k, ~uint64_t(0)); }
    bool full(int k) const { return key[k - 1] != ~uint64_t(0); }
    //! The bits of the k-th nearest distance (all ones until k are kept).
    uint32_t worst(int k) const { return uint32_t(key[k - 1] >> 32); }
    //! Puts x in its place (none when it is not among the k nearest), without a branch.
    void insert(uint64_t x, int k) {
        if (k == 8) return insert<8>(x);  // the default, unrolled
        for (int at = k - 1; at > 0; --at) key[at] = larger(key[at - 1], smaller(x, key[at]));
        key[0] = smaller(x, key[0]);
    }
    template <int K>
    void insert(uint64_t x) {
        for (int at = K - 1; at > 0; --at) key[at] = larger(key[at - 1], smaller(x, key[at]));
        key[0] = smaller(x, key[0]);
    }
    // Values, not std::min's references: the compiler selects them without a branch.
    static uint64_t smaller(uint64_t a, uint64_t b) { return a < b ? a : b; }
    static uint64_t larger(uint64_t a, uint64_t b) { return a > b ? a : b; }
    void finish(int k) { kept = int(std::find(key, key + k, ~uint64_t(0)) - key); }
};

// A cell of a search shell: its squared distance and its samples.
struct ShellCell {
    double d2;
    uint32_t begin, end;  //!< its samples
    int32_t x, y, z;      //!< below 2^24
};

// Calls cell(x, y, z) for the cells of `grid` that reach within `radius` of p.
template <typename CellFn>
void cells_near(const Grid& grid, const Vec3& p, double radius, CellFn&& cell) {
    int64_t lo[3], hi[3];
    grid.range(p, radius, lo, hi);
    const double r2 = radius * radius;
    for (int64_t z = lo[2]; z <= hi[2]; ++z)
        for (int64_t y = lo[1]; y <= hi[1]; ++y)
            for (int64_t x = lo[0]; x <= hi[0]; ++x)
                if (grid.distance2(p, x, y, z) <= r2) cell(x, y, z);
}

// Runs work(i) for i in [0, count) in blocks of `block` on `threads` threads.
template <typename WorkFn>
void parallel_for(int threads, size_t count, size_t block, WorkFn&& work) {
    const size_t blocks = (count + block - 1) / block;
    std::atomic<size_t> next{0};
    std::atomic<bool> stop{false};
    run_on_threads(threads, stop, [&](bool) {
        for (size_t b; !stop && (b = next++) < blocks;)
            for (size_t i = b * block; i < std::min(count, (b + 1) * block); ++i) work(i);
    });
}

class Transfer {
public:
    Transfer(const PointsView& points, const ColorsView& colors, const Mesh& mesh, const ColorTransferOptions& options,
             ColorTransferStats& stats)
        : points_(points), colors_(colors), mesh_(mesh), options_(options), stats_(stats),
          threads_(resolve_threads(options.threads)), frame_(mesh_frame(mesh)) {
        for (const Vec3& p : mesh.vertices) box_.extend(p);
    }

    std::vector<float> run() {
        const size_t nv = mesh_.vertices.size();
        out_.assign(nv * size_t(colors_.channels), 0.0f);
        coloured_.assign(nv, 0);
        // The first radius: about 2k samples in a disc of it at the mean density P / area. The
        // reach: `radii` radii, each twice the last, and at least half a mean edge.
        const double area = frame_.area > 0.0 ? frame_.area : box_.sizes().squaredNorm();
        first_radius_ = std::sqrt(2.0 * options_.neighbors * area / (M_PI * double(points_.count)));
        if (!(first_radius_ > 0.0)) first_radius_ = box_.sizes().norm() + 1.0;
        double mean_edge = 0.0;
        for (double e : frame_.edge) mean_edge += e;
        mean_edge /= double(nv);
        reach_ = std::max(first_radius_ * double(int64_t(1) << (options_.radii - 1)), 0.5 * mean_edge);
        // The bands, within the reach (a sheet farther away holds no sample within it): vertex
        // cells about as large as that search.
        const VertexCells vc = vertex_cells(mesh_.vertices, frame_.normals, 2.0 * (reach_ + mean_edge));
        bands_.resize(nv);
        parallel_for(threads_, nv, kVertexBlock, [&](size_t v) { bands_[v] = own_band(mesh_, frame_, vc, v, reach_); });
        const SampleCells cells = sort_samples();
        search(cells);
        fill_from_neighbors();
        stats_.first_radius = first_radius_;
        stats_.reach = reach_;
        return std::move(out_);
    }

private:
    // One pass over the rows (it also counts the finite ones and checks float colours) lists the
    // samples within the reach of a vertex, chunk by chunk, with their block; they are then moved
    // into their blocks, each chunk into its own part of every block, so that the order within a
    // block is the rows' order; and each block is sorted by cell. Cells are three first radii
    // wide: most vertices find their k nearest in their own cell and a few around.
    SampleCells sort_samples() {
        SampleCells sc;
        sc.cells = grid_around(box_, reach_, 3.0 * first_radius_, kMaxBlocks << 9);
        MarkedCells& blocks = sc.blocks;
        blocks.grid = sc.cells;
        blocks.grid.cell = 8.0 * sc.cells.cell;
        blocks.grid.inverse = 1.0 / blocks.grid.cell;
        for (int a = 0; a < 3; ++a) blocks.grid.dims[a] = (sc.cells.dims[a] + 7) / 8;
        blocks.words.resize(size_t((blocks.grid.cells() + 63) / 64));
        for (const Vec3& v : mesh_.vertices)
            cells_near(blocks.grid, v, reach_, [&](int64_t x, int64_t y, int64_t z) { blocks.mark(blocks.grid.index(x, y, z)); });
        blocks.finish();
        const size_t nb = size_t(blocks.count);

        const std::ptrdiff_t n = points_.count;
        const size_t chunks = size_t(std::clamp<std::ptrdiff_t>((n + kRowBlock - 1) / kRowBlock, 1, 4 * threads_));
        const std::ptrdiff_t per_chunk = (n + std::ptrdiff_t(chunks) - 1) / std::ptrdiff_t(chunks);
        const auto rows_of = [&](size_t c) {
            const std::ptrdiff_t begin = std::min(n, std::ptrdiff_t(c) * per_chunk);
            return std::make_pair(begin, std::min(n, begin + per_chunk));
        };
        // The rank of every block (-1: not marked), for the passes' and the search's lookups.
        std::vector<int32_t>& rank_of = sc.rank_of;
        rank_of.resize(size_t(blocks.grid.cells()));
        for (size_t b = 0; b < rank_of.size(); ++b) rank_of[b] = int32_t(blocks.rank(int64_t(b)));
        // One pass: each row gets its block (or kNotListed) and code, and each chunk counts its
        // samples per block. The same buffer then holds the sorted codes and rows (as many or
        // fewer): fresh memory costs a page fault per 4 KiB, a large part of this pass's time.
        std::unique_ptr<uint32_t[]> listed(new uint32_t[2 * size_t(n)]);  // row i: block, code at 2 i
        std::vector<std::vector<uint32_t>> at(chunks);
        std::vector<int64_t> finite(chunks, 0);
        std::vector<std::ptrdiff_t> bad(chunks, -1);
        const bool check = is_float(colors_.type);
        parallel_for(threads_, chunks, 1, [&](size_t c) {
            if (check) bad[c] = first_bad_color(points_, colors_, rows_of(c).first, rows_of(c).second);
            at[c].assign(nb, 0);
            const auto [begin, end] = rows_of(c);
            uint32_t* out = listed.get() + 2 * begin;
            finite[c] = points_.is_float32
                ? list_rows<float>(begin, end, sc.cells, blocks.grid, rank_of.data(), at[c].data(), out)
                : list_rows<double>(begin, end, sc.cells, blocks.grid, rank_of.data(), at[c].data(), out);
        });
        for (size_t c = 0; c < chunks; ++c)
            if (bad[c] >= 0) throw_bad_color(bad[c]);
        for (int64_t f : finite) stats_.samples += f;
        if (stats_.samples == 0)
            throw InvalidInput("colors: no point has finite coordinates, so no colour can be carried over");
        // Where each chunk's samples of each block go: blocks in order, chunks in order within one.
        std::vector<uint32_t> block_start(nb + 1, 0);
        for (size_t b = 0; b < nb; ++b) {
            uint32_t next = block_start[b];
            for (size_t c = 0; c < chunks; ++c) {
                const uint32_t here = at[c][b];
                at[c][b] = next;
                next += here;
            }
            block_start[b + 1] = next;
        }
        const size_t total = block_start[nb];
        std::unique_ptr<SampleCells::Sample[]> by_block(new SampleCells::Sample[total]);
        SampleCells::Sample* samples = by_block.get();
        parallel_for(threads_, chunks, 1, [&](size_t c) {
            std::vector<uint32_t>& to = at[c];
            const auto [begin, end] = rows_of(c);
            const uint32_t* in = listed.get();
            for (std::ptrdiff_t i = begin; i < end; ++i) {
                const uint32_t b = in[2 * i];
                if (b != kNotListed) samples[to[b]++] = {uint32_t(i), in[2 * i + 1]};
            }
        });
        // Each block by cell (a stable counting sort).
        sc.start.assign(512 * nb + 1, uint32_t(total));
        sc.code = std::move(listed);
        uint32_t* code = sc.code.get();
        uint32_t* index = code + total;
        sc.index = index;
        parallel_for(threads_, nb, 16, [&](size_t b) {
            uint32_t count[512] = {0}, fill[512];
            for (uint32_t i = block_start[b]; i < block_start[b + 1]; ++i) ++count[samples[i].cell()];
            uint32_t* start = &sc.start[512 * b];
            for (uint32_t f = 0, next = block_start[b]; f < 512; next += count[f++]) start[f] = fill[f] = next;
            for (uint32_t i = block_start[b]; i < block_start[b + 1]; ++i) {
                const uint32_t to = fill[samples[i].cell()]++;
                code[to] = samples[i].code;
                index[to] = samples[i].index;
            }
        });
        return sc;
    }

    // The rows [begin, end) of T coordinates: for each, its block's rank and its code into `out`
    // (two values a row; kNotListed unless it lies in a marked block of `cells`, whose blocks are
    // `blocks`), counted per block into `count`; returns the number of rows with finite
    // coordinates. Positions are taken in 1/kOffsets of a cell, so that the cell and the offset in
    // it come from one conversion; the bounds test turns non-finite rows away too.
    template <typename T>
    int64_t list_rows(std::ptrdiff_t begin, std::ptrdiff_t end, const Grid& cells, const Grid& blocks,
                      const int32_t* __restrict rank, uint32_t* __restrict count, uint32_t* __restrict out) const {
        const char* base = static_cast<const char*>(points_.data);
        const std::ptrdiff_t rs = points_.row_stride, cs = points_.col_stride;
        const double scale = double(kOffsets) * cells.inverse;
        const double o0 = cells.origin.x(), o1 = cells.origin.y(), o2 = cells.origin.z();
        const double l0 = double(kOffsets) * double(cells.dims[0]), l1 = double(kOffsets) * double(cells.dims[1]),
                     l2 = double(kOffsets) * double(cells.dims[2]);
        const uint32_t bx = uint32_t(blocks.dims[0]), by = uint32_t(blocks.dims[1]);
        int64_t outside_finite = 0, outside = 0;
        for (std::ptrdiff_t i = begin; i < end; ++i, out += 2) {
            const char* row = base + i * rs;
            T x, y, z;
            std::memcpy(&x, row, sizeof(T));
            std::memcpy(&y, row + cs, sizeof(T));
            std::memcpy(&z, row + 2 * cs, sizeof(T));
            out[0] = kNotListed;
            // In 1/kOffsets of a cell (NaN fails the test too).
            const double g0 = (double(x) - o0) * scale, g1 = (double(y) - o1) * scale, g2 = (double(z) - o2) * scale;
            if (!(g0 >= 0.0 && g0 < l0 && g1 >= 0.0 && g1 < l1 && g2 >= 0.0 && g2 < l2)) {
                ++outside;
                outside_finite += std::isfinite(x) && std::isfinite(y) && std::isfinite(z);
                continue;
            }
            const uint32_t a0 = uint32_t(g0), a1 = uint32_t(g1), a2 = uint32_t(g2);  // below 2^31: the grid is bounded
            constexpr int to_block = kOffsetBits + 3;
            const int32_t b = rank[((a2 >> to_block) * by + (a1 >> to_block)) * bx + (a0 >> to_block)];
            if (b < 0) continue;
            const uint32_t fine = ((a2 >> kOffsetBits) & 7u) << 6 | ((a1 >> kOffsetBits) & 7u) << 3 | ((a0 >> kOffsetBits) & 7u);
            ++count[b];
            const uint32_t offset = (a2 & kOffsetMask) << (2 * kOffsetBits) | (a1 & kOffsetMask) << kOffsetBits | (a0 & kOffsetMask);
            out[0] = uint32_t(b);
            out[1] = fine << (3 * kOffsetBits) | offset;
        }
        return (end - begin) - outside + outside_finite;
    }

    [[noreturn]] void throw_bad_color(std::ptrdiff_t row) const {
        std::string values;
        for (int k = 0; k < colors_.channels; ++k) {
            char text[32];
            std::snprintf(text, sizeof text, "%s%g", k ? ", " : "", channel_at(colors_, row, k));
            values += text;
        }
        throw InvalidInput("colors: float colours must lie in 0-1, but row " + std::to_string(row) + " holds (" + values +
                           "); divide 0-255 colours by 255 (or pass them as uint8) and replace NaN");
    }

    // The cells within `radius` of p that hold samples, into `shell`, nearest first. Their
    // distances are Grid::distance2's (the same sums) from each axis's part, computed once per
    // slab; a block's rank is looked up once for its cells in a row.
    static void list_shell(const SampleCells& cells, const Vec3& p, double radius, std::vector<ShellCell>& shell) {
        const Grid& grid = cells.cells;
        const Grid& blocks = cells.blocks.grid;
        const double r2 = radius * radius;
        thread_local std::vector<double> out2[3];  // per axis: the squared distance from p to each slab of the box
        int64_t lo[3], hi[3];
        grid.range(p, radius, lo, hi);
        for (int a = 0; a < 3; ++a) {
            out2[a].resize(size_t(hi[a] - lo[a] + 1));
            for (int64_t c = lo[a]; c <= hi[a]; ++c) {
                const double low = grid.origin[a] + double(c) * grid.cell;
                const double out = std::max({low - p[a], p[a] - low - grid.cell, 0.0});
                out2[a][size_t(c - lo[a])] = out * out;
            }
        }
        shell.clear();
        for (int64_t z = lo[2]; z <= hi[2]; ++z) {
            const double dz2 = out2[2][size_t(z - lo[2])];
            if (!(dz2 <= r2)) continue;  // sums of squares only grow, rounded too
            for (int64_t y = lo[1]; y <= hi[1]; ++y) {
                const double dy2 = out2[1][size_t(y - lo[1])];
                if (!(dy2 <= r2)) continue;
                int64_t block = -1, rank = -1;
                for (int64_t x = lo[0]; x <= hi[0]; ++x) {
                    const double d2 = (out2[0][size_t(x - lo[0])] + dy2) + dz2;
                    if (!(d2 <= r2)) continue;
                    const int64_t b = blocks.index(x >> 3, y >> 3, z >> 3);
                    if (b != block) block = b, rank = cells.rank_of[size_t(b)];
                    if (rank < 0) continue;
                    const size_t at = size_t(512 * rank + SampleCells::fine(x, y, z));
                    const uint32_t begin = cells.start[at], end = cells.start[at + 1];
                    if (begin != end) shell.push_back({d2, begin, end, int32_t(x), int32_t(y), int32_t(z)});
                }
            }
        }
        for (size_t a = 1; a < shell.size(); ++a)  // nearest first (a few cells: insertion)
            for (size_t b = a; b > 0 && shell[b].d2 < shell[b - 1].d2; --b) std::swap(shell[b], shell[b - 1]);
    }

    // One vertex's k nearest samples within the reach and [lo, hi] along its normal, into `near`:
    // those within the first shell, else within twice that, and so on up to the reach, until k
    // lie within one (fewer when fewer lie within the reach). A radius's cells are taken nearest
    // first until one lies beyond the k-th nearest kept. Sets `kept_out` when the band turned
    // away a sample nearer than the farthest kept.
    void nearest(const SampleCells& cells, size_t v, float lo, float hi, Nearest& near, bool& kept_out) const {
        const Grid& grid = cells.cells;
        const int k = options_.neighbors;
        const Vec3& pv = mesh_.vertices[v];
        const Vec3f n = frame_.normals[v].cast<float>();
        const float step = float(grid.cell / double(kOffsets)), reach2 = float(reach_ * reach_);
        // The nearest the band turned away, as a float's bits (they order as it does, for it is
        // never negative); the test at the end needs only those nearer than the k-th.
        uint32_t turned_away = kInfBits;
        thread_local std::vector<ShellCell> shell;
        thread_local std::vector<uint32_t> scratch;  // per cell: squared distances' bits, then those within the worst
        for (double radius = std::min(kFirstShell * first_radius_, reach_);; radius = std::min(2.0 * radius, reach_)) {
            const bool last = radius >= reach_;
            const double r2 = radius * radius;
            list_shell(cells, pv, radius, shell);
            // Only samples within the radius (in float, the largest at most r2, as the cells' test
            // in double; in the last, the squared reach in float): most vertices find k within the
            // first, and those beyond it would only be offered to be pushed out.
            float bound = last ? reach2 : float(r2);
            if (!last && double(bound) > r2) bound = std::nextafter(bound, 0.0f);
            uint32_t bound_bits;
            std::memcpy(&bound_bits, &bound, 4);
            near.clear(k);
            for (const ShellCell& c : shell) {
                const uint32_t worst = std::min(bound_bits, near.worst(k));
                if (near.full(k) && c.d2 > double(Nearest::as_float(worst))) break;
                const uint32_t begin = c.begin, end = c.end;
                const Vec3f corner =
                    (grid.origin + grid.cell * Vec3(double(c.x), double(c.y), double(c.z)) - pv).cast<float>();
                // Distances first, in a loop the compiler vectorises; then, without a branch, the
                // few within the worst kept; then those in the band go in (no branch either).
                const uint32_t* in = cells.code.get() + begin;
                const size_t m = end - begin;
                if (scratch.size() < 2 * m) scratch.resize(2 * m);
                uint32_t* dist2 = scratch.data();
                uint32_t* near_ones = dist2 + m;
                const float cx = corner.x() + 0.5f * step, cy = corner.y() + 0.5f * step, cz = corner.z() + 0.5f * step;
                for (size_t j = 0; j < m; ++j) {
                    const uint32_t code = in[j];
                    const float dx = cx + step * float(code & kOffsetMask), dy = cy + step * float((code >> kOffsetBits) & kOffsetMask),
                                dz = cz + step * float((code >> (2 * kOffsetBits)) & kOffsetMask);
                    const float d2 = dx * dx + dy * dy + dz * dz;
                    std::memcpy(&dist2[j], &d2, 4);
                }
                size_t count = 0;
                for (size_t j = 0; j < m; ++j) {
                    near_ones[count] = uint32_t(j);
                    count += dist2[j] <= worst;
                }
                for (size_t w = 0; w < count; ++w) {
                    const size_t j = near_ones[w];
                    const uint32_t code = in[j];
                    const float dx = cx + step * float(code & kOffsetMask), dy = cy + step * float((code >> kOffsetBits) & kOffsetMask),
                                dz = cz + step * float((code >> (2 * kOffsetBits)) & kOffsetMask);
                    const float a = dx * n.x() + dy * n.y() + dz * n.z();
                    const bool in_band = (a >= lo) & (a <= hi);
                    turned_away = std::min(turned_away, in_band ? uint32_t(kInfBits) : dist2[j]);
                    near.insert(in_band ? uint64_t(dist2[j]) << 32 | cells.index[begin + j] : ~uint64_t(0), k);
                }
            }
            if (near.full(k) || last) break;
        }
        near.finish(k);
        kept_out = near.kept > 0 && turned_away < near.worst(near.kept);
    }

    // Each vertex: its k nearest samples on its side within the reach (if it finds any). When its
    // side leaves fewer than half of k while k or more lie around, the band is a fold of the mesh
    // rather than a thin part, and the k nearest around are taken. Vertices are taken block by
    // block, so that those sharing samples look them up one after another, and each work item
    // fetches its samples' colours before it averages them.
    void search(const SampleCells& cells) {
        const size_t nv = mesh_.vertices.size();
        const int k = options_.neighbors, enough = (k + 1) / 2;
        std::vector<std::pair<int64_t, int32_t>> order(nv);
        {
            std::vector<uint32_t> start(size_t(cells.blocks.grid.cells()) + 1, 0);
            std::vector<int64_t> key(nv);
            for (size_t v = 0; v < nv; ++v) {
                int64_t lo[3], hi[3];
                cells.blocks.grid.range(mesh_.vertices[v], 0.0, lo, hi);
                key[v] = cells.blocks.grid.index(lo[0], lo[1], lo[2]);
                ++start[size_t(key[v]) + 1];
            }
            for (size_t b = 1; b < start.size(); ++b) start[b] += start[b - 1];
            for (size_t v = 0; v < nv; ++v) order[start[size_t(key[v])]++] = {key[v], int32_t(v)};
        }
        std::vector<uint8_t> thin(nv, 0);
        const size_t chunks = (nv + kVertexBlock - 1) / kVertexBlock;
        parallel_for(threads_, chunks, 1, [&](size_t chunk) {
            thread_local std::vector<Nearest> found;
            const size_t first = chunk * kVertexBlock, count = std::min(nv, first + kVertexBlock) - first;
            found.resize(count);
            for (size_t j = 0; j < count; ++j) {
                const size_t v = size_t(order[first + j].second);
                Nearest& near = found[j];
                bool kept_out = false;
                nearest(cells, v, float(bands_[v].lo), float(bands_[v].hi), near, kept_out);
                if (near.kept < enough && (bands_[v].lo > -kInf || bands_[v].hi < kInf)) {
                    // So few on its side: if k or more lie around, the band is a fold of the mesh, not a thin part.
                    Nearest any;
                    bool unused = false;
                    nearest(cells, v, -std::numeric_limits<float>::infinity(), std::numeric_limits<float>::infinity(), any,
                            unused);
                    if (any.kept == k) near = any, kept_out = false;
                }
                thin[v] = near.kept > 0 && kept_out;
                for (int q = 0; q < near.kept; ++q)
                    __builtin_prefetch(static_cast<const char*>(colors_.data) + std::ptrdiff_t(near.index(q)) * colors_.row_stride);
            }
            for (size_t j = 0; j < count; ++j)
                if (found[j].kept > 0) average(size_t(order[first + j].second), found[j]);
        });
        for (size_t v = 0; v < nv; ++v) {
            stats_.from_samples += coloured_[v];
            stats_.thin_vertices += thin[v];
        }
    }

    // The distance-weighted mean: weights 1 / (d + d_max / 2), so the nearest sample weighs at
    // most three times the farthest one kept.
    void average(size_t v, const Nearest& near) {
        const int channels = colors_.channels;
        const double soften = 0.5 * std::sqrt(double(near.d2(near.kept - 1)));
        double sum[4] = {0, 0, 0, 0}, weights = 0.0;
        for (int j = 0; j < near.kept; ++j) {
            const double w = 1.0 / (std::sqrt(double(near.d2(j))) + soften + 1e-300);
            weights += w;
            for (int c = 0; c < channels; ++c) sum[c] += w * channel_at(colors_, std::ptrdiff_t(near.index(j)), c);
        }
        const double scale = 1.0 / (weights * full_scale(colors_.type));
        for (int c = 0; c < channels; ++c)
            out_[v * size_t(channels) + size_t(c)] = float(std::clamp(sum[c] * scale, 0.0, 1.0));
        coloured_[v] = 1;
    }

    // Vertices without samples take the mean of their coloured edge neighbours, ring after ring
    // out from the coloured ones; a piece with none takes the mean of all coloured vertices.
    void fill_from_neighbors() {
        const size_t nv = mesh_.vertices.size();
        const size_t channels = size_t(colors_.channels);
        std::vector<int32_t> open;
        for (size_t v = 0; v < nv; ++v)
            if (!coloured_[v]) open.push_back(int32_t(v));
        stats_.from_neighbors = int64_t(open.size());
        while (!open.empty()) {
            std::vector<int32_t> ring, rest;
            std::vector<float> values;
            for (int32_t v : open) {
                double sum[4] = {0, 0, 0, 0};
                int n = 0;
                for (int64_t j = frame_.ring_start[size_t(v)]; j < frame_.ring_start[size_t(v) + 1]; ++j) {
                    const size_t u = size_t(frame_.ring[size_t(j)]);
                    if (coloured_[u] != 1) continue;
                    for (size_t c = 0; c < channels; ++c) sum[c] += out_[u * channels + c];
                    ++n;
                }
                if (n == 0) {
                    rest.push_back(v);
                    continue;
                }
                ring.push_back(v);
                for (size_t c = 0; c < channels; ++c) values.push_back(float(sum[c] / n));
            }
            if (ring.empty()) break;
            for (size_t i = 0; i < ring.size(); ++i) {
                std::copy(values.begin() + std::ptrdiff_t(i * channels), values.begin() + std::ptrdiff_t((i + 1) * channels),
                          out_.begin() + std::ptrdiff_t(size_t(ring[i]) * channels));
                coloured_[size_t(ring[i])] = 1;
            }
            open.swap(rest);
        }
        if (open.empty()) return;
        double sum[4] = {0, 0, 0, 0};
        int64_t n = 0;
        for (size_t v = 0; v < nv; ++v)
            if (coloured_[v]) {
                for (size_t c = 0; c < channels; ++c) sum[c] += out_[v * channels + c];
                ++n;
            }
        for (int32_t v : open)
            for (size_t c = 0; c < channels; ++c) out_[size_t(v) * channels + c] = n ? float(sum[c] / double(n)) : 0.5f;
    }

    const PointsView& points_;
    const ColorsView& colors_;
    const Mesh& mesh_;
    const ColorTransferOptions& options_;
    ColorTransferStats& stats_;
    const int threads_;
    const MeshFrame frame_;
    Eigen::AlignedBox3d box_;
    double first_radius_ = 0.0, reach_ = 0.0;
    std::vector<Band> bands_;
    std::vector<float> out_;
    std::vector<uint8_t> coloured_;
};

}  // namespace

std::vector<float> transfer_colors(const PointsView& points, const ColorsView& colors, const Mesh& mesh,
                                   const ColorTransferOptions& options, ColorTransferStats& stats) {
    stats = ColorTransferStats();
    if (colors.channels != 3 && colors.channels != 4)
        throw InvalidInput("colors must have 3 (RGB) or 4 (RGBA) columns; got " + std::to_string(colors.channels));
    if (colors.count != points.count)
        throw InvalidInput("colors must have one row per point: " + std::to_string(points.count) + " points but " +
                           std::to_string(colors.count) + " colour rows");
    if (points.count <= 0 || points.data == nullptr || colors.data == nullptr)
        throw InvalidInput("colors: no points to take colours from");
    if (uint64_t(points.count) > uint64_t(std::numeric_limits<uint32_t>::max()))
        throw InvalidInput("colors: at most 2^32 - 1 points can carry colours; subsample the cloud");
    if (mesh.vertices.empty()) throw InvalidInput("colors: the mesh has no vertices");
    if (options.neighbors < 1 || options.neighbors > kMaxNeighbors)
        throw InvalidInput("colors: neighbors must be 1 to " + std::to_string(kMaxNeighbors));
    if (options.radii < 1 || options.radii > 16) throw InvalidInput("colors: radii must be 1 to 16");
    ColorTransferOptions o = options;
    o.neighbors = int(std::min<std::ptrdiff_t>(o.neighbors, points.count));
    if (points.count < kThreadedRows) o.threads = 1;  // below that, starting threads costs more than it saves
    return Transfer(points, colors, mesh, o, stats).run();
}

}  // namespace scanquad
