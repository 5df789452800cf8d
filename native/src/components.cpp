#include "components.h"

#include "exceptions.h"
#include "genus_estimate.h"
#include "input.h"
#include "knn.h"
#include "mesh_check.h"
#include "union_find.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <map>
#include <numeric>
#include <string>

namespace scanquad {
namespace {

double median(std::vector<double> v) {
    if (v.empty()) return 0.0;
    const size_t mid = v.size() / 2;
    std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(mid), v.end());
    return v[mid];
}

}  // namespace

namespace {

// A cubic cell of `size` about p, packed into 64 bits (21 bits per axis; far-apart cells that
// share a key only add links between pieces that are then a wrap-around apart, beyond any cloud
// prepare_points makes, which lies in [-1, 1]).
uint64_t cell_key(int64_t x, int64_t y, int64_t z) {
    const uint64_t m = (uint64_t(1) << 21) - 1;
    return (uint64_t(x) & m) | ((uint64_t(y) & m) << 21) | ((uint64_t(z) & m) << 42);
}

std::array<int64_t, 3> cell_of(const Vec3f& p, double size) {
    return {int64_t(std::floor(double(p.x()) / size)), int64_t(std::floor(double(p.y()) / size)),
            int64_t(std::floor(double(p.z()) / size))};
}

// Cells occupied by the points, in increasing key order, and the cell of each point.
struct CellIndex {
    std::vector<uint64_t> keys;               // sorted, unique
    std::vector<std::array<int64_t, 3>> at;   // integer coordinates of each cell
    std::vector<uint32_t> cell;               // cell of each point
    int64_t find(uint64_t key) const {
        const auto it = std::lower_bound(keys.begin(), keys.end(), key);
        return it != keys.end() && *it == key ? int64_t(it - keys.begin()) : -1;
    }
};

CellIndex index_cells(const std::vector<Vec3f>& points, double size) {
    CellIndex out;
    std::vector<std::pair<uint64_t, uint32_t>> order(points.size());
    for (size_t i = 0; i < points.size(); ++i) {
        const auto c = cell_of(points[i], size);
        order[i] = {cell_key(c[0], c[1], c[2]), uint32_t(i)};
    }
    std::sort(order.begin(), order.end());
    out.cell.resize(points.size());
    for (const auto& [key, i] : order) {
        if (out.keys.empty() || out.keys.back() != key) {
            out.keys.push_back(key);
            out.at.push_back(cell_of(points[i], size));
        }
        out.cell[i] = uint32_t(out.keys.size() - 1);
    }
    return out;
}

}  // namespace

Components find_components(const std::vector<Vec3f>& points, const ComponentOptions& options, Progress* progress) {
    Components out;
    const size_t n = points.size();
    if (n < 2) throw InvalidInput("finding connected pieces needs at least 2 points");
    const int k = std::max(1, options.neighbors);

    // The sampling density: the median distance to the k-th neighbour, over evenly strided
    // samples. Above spacing_probes samples it is measured in the strided subset alone and scaled
    // by sqrt(stride): on a surface that distance grows with the square root of the thinning.
    const size_t stride = std::max<size_t>(1, n / size_t(std::max<int64_t>(1, options.spacing_probes)));
    std::vector<Vec3f> subset;
    subset.reserve(n / stride + 1);
    for (size_t i = 0; i < n; i += stride) subset.push_back(points[i]);
    // Distinct positions only: a cloud whose samples are repeated (each point 100 times) has the
    // density of its distinct points, not a spacing of zero.
    const auto less = [](const Vec3f& a, const Vec3f& b) {
        return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
    };
    std::sort(subset.begin(), subset.end(), less);
    subset.erase(std::unique(subset.begin(), subset.end()), subset.end());
    {
        const NearestNeighbors index(subset);
        std::vector<uint32_t> idx;
        std::vector<double> d2;
        std::vector<double> probes;
        probes.reserve(subset.size());
        for (const Vec3f& p : subset) {
            index.knn(p.cast<double>(), k + 1, idx, d2);  // the first is the sample itself
            if (!d2.empty() && d2.back() > 0.0) probes.push_back(std::sqrt(d2.back()));
        }
        out.spacing = median(probes) / std::sqrt(double(stride));
    }
    if (!(out.spacing > 0.0)) out.spacing = 1e-6;  // fewer than k + 1 distinct positions: link only equals
    out.link_radius = options.radius_factor * out.spacing;
    if (progress) progress->update(0.3);

    // The neighbourhood graph, on a grid: samples in one cell of half the link radius, or in
    // 26-adjacent cells, are linked (each cell holds about a dozen samples of a surface sampled at
    // the median spacing, so this links what the link radius links, at a grid's cost).
    const double cell = 0.5 * out.link_radius;
    const CellIndex cells = index_cells(points, cell);
    const size_t nc = cells.keys.size();
    UnionFind<uint32_t> sets(nc);
    for (size_t c = 0; c < nc; ++c) {
        const auto& a = cells.at[c];
        for (int64_t dz = 0; dz <= 1; ++dz)
            for (int64_t dy = dz ? -1 : 0; dy <= 1; ++dy)
                for (int64_t dx = (dz || dy) ? -1 : 1; dx <= 1; ++dx) {  // 13 offsets: each pair once
                    const int64_t o = cells.find(cell_key(a[0] + dx, a[1] + dy, a[2] + dz));
                    if (o >= 0) sets.unite(uint32_t(c), uint32_t(o));
                }
        if (progress && (c & 4095) == 0) progress->update(0.3 + 0.6 * double(c) / double(nc));
    }

    // Pieces in the order of their first sample.
    std::vector<int64_t> piece_of(nc, -1);
    std::vector<std::vector<int64_t>> all;
    std::vector<std::vector<uint32_t>> all_cells;
    for (size_t i = 0; i < n; ++i) {
        const uint32_t root = sets.find(cells.cell[i]);
        if (piece_of[root] < 0) {
            piece_of[root] = int64_t(all.size());
            all.emplace_back();
            all_cells.emplace_back();
        }
        all[size_t(piece_of[root])].push_back(int64_t(i));
    }
    for (size_t c = 0; c < nc; ++c) all_cells[size_t(piece_of[sets.find(uint32_t(c))])].push_back(uint32_t(c));
    size_t largest = 0;
    for (const auto& p : all) largest = std::max(largest, p.size());
    // A cloud that is one connected piece is meshed whole, however few its samples: only pieces
    // beside others can be debris.
    const double keep_from = all.size() == 1
        ? 0.0 : std::max(double(options.min_points), options.min_fraction * double(largest));

    std::vector<size_t> kept;
    for (size_t p = 0; p < all.size(); ++p) {
        if (double(all[p].size()) < keep_from) {
            ++out.dropped_pieces;
            out.dropped_points += int64_t(all[p].size());
        } else {
            kept.push_back(p);
        }
    }

    // A kept piece much smaller than a neighbour (below fragment_fraction of its samples) and
    // within about fragment_gap link radii of it is part of the same object seen through a gap in
    // the scan (a foot beyond a shadowed ankle): it joins that neighbour. Neighbours: kept pieces
    // in 26-adjacent cells of fragment_gap link radii.
    UnionFind<uint32_t> joined(kept.size());
    if (kept.size() > 1 && options.fragment_gap > 0.0) {
        const double coarse = options.fragment_gap * out.link_radius;
        std::vector<std::pair<uint64_t, uint32_t>> occupied;  // (coarse cell, kept piece)
        for (size_t q = 0; q < kept.size(); ++q)
            for (uint32_t c : all_cells[kept[q]]) {
                const auto& a = cells.at[c];
                const Vec3f centre = Vec3f(float((double(a[0]) + 0.5) * cell), float((double(a[1]) + 0.5) * cell),
                                           float((double(a[2]) + 0.5) * cell));
                const auto b = cell_of(centre, coarse);
                occupied.emplace_back(cell_key(b[0], b[1], b[2]), uint32_t(q));
            }
        std::sort(occupied.begin(), occupied.end());
        occupied.erase(std::unique(occupied.begin(), occupied.end()), occupied.end());
        for (const auto& [key, q] : occupied) {
            const int64_t m = (int64_t(1) << 21) - 1;
            const int64_t x = int64_t(key & uint64_t(m)), y = int64_t((key >> 21) & uint64_t(m)),
                          z = int64_t((key >> 42) & uint64_t(m));
            for (int64_t dx = -1; dx <= 1; ++dx)
                for (int64_t dy = -1; dy <= 1; ++dy)
                    for (int64_t dz = -1; dz <= 1; ++dz) {
                        const uint64_t other = cell_key(x + dx, y + dy, z + dz);
                        auto it = std::lower_bound(occupied.begin(), occupied.end(), std::make_pair(other, uint32_t(0)));
                        for (; it != occupied.end() && it->first == other; ++it) {
                            const size_t a = all[kept[q]].size(), b = all[kept[it->second]].size();
                            if (it->second != q && double(std::min(a, b)) < options.fragment_fraction * double(std::max(a, b)))
                                joined.unite(q, it->second);
                        }
                    }
        }
    }
    std::vector<int64_t> group_of(kept.size(), -1);
    for (size_t q = 0; q < kept.size(); ++q) {
        const uint32_t root = joined.find(uint32_t(q));
        if (group_of[root] < 0) {
            group_of[root] = int64_t(out.pieces.size());
            out.pieces.emplace_back();
            out.area.push_back(0.0);
        }
        const size_t g = size_t(group_of[root]);
        out.pieces[g].insert(out.pieces[g].end(), all[kept[q]].begin(), all[kept[q]].end());
        // Surface: the occupied cells, each c^2 / 1.5 (a plane crosses 1.5 cells of a cubic grid
        // per cell area, on average over all orientations).
        out.area[g] += double(all_cells[kept[q]].size()) * cell * cell / 1.5;
    }
    for (auto& p : out.pieces) std::sort(p.begin(), p.end());
    return out;
}

Mesh quad_mesh_components(const PointsView& view, const Options& options, const ProgressFn& progress_fn,
                          Report& report) {
    const auto start = std::chrono::steady_clock::now();
    Progress progress(progress_fn);
    progress.begin("components");
    LocalPoints local = prepare_points(view);
    Components found = find_components(local.points, {}, &progress);
    if (found.pieces.empty()) {  // nothing but debris: mesh the whole cloud as one piece, as "sphere" would
        report.warnings.push_back("no piece of the cloud is large enough on its own; meshed all " +
                                  std::to_string(local.points.size()) + " points as one piece");
        found.pieces.assign(1, std::vector<int64_t>(local.points.size()));
        std::iota(found.pieces[0].begin(), found.pieces[0].end(), int64_t(0));
        found.area.assign(1, 1.0);
        found.dropped_pieces = found.dropped_points = 0;
    }
    progress.end();
    report.points_dropped = local.dropped;
    if (local.dropped)
        report.warnings.push_back("dropped " + std::to_string(local.dropped) + " points with NaN or Inf coordinates");
    report.pieces_dropped = found.dropped_pieces;
    report.debris_points = found.dropped_points;
    std::vector<std::pair<std::string, double>> seconds{
        {"components", std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()}};

    Options inner = options;
    inner.topology_auto = false;
    inner.fill_bridges = true;
    double total_area = 0.0;
    for (double a : found.area) total_area += a;
    Mesh out;
    double estimate_seconds = 0.0;
    int64_t estimated = -1, missing = 0;  // handles the data show (pieces with an estimate), and not found
    for (size_t k = 0; k < found.pieces.size(); ++k) {
        const std::vector<int64_t>& piece = found.pieces[k];
        std::vector<Vec3f> pts(piece.size());
        for (size_t i = 0; i < piece.size(); ++i) pts[i] = local.points[size_t(piece[i])];
        PointsView pv;
        pv.data = pts.data();
        pv.count = std::ptrdiff_t(pts.size());
        pv.row_stride = sizeof(Vec3f);
        pv.col_stride = sizeof(float);
        pv.is_float32 = true;
        if (options.target_faces > 0)
            inner.target_faces = std::max<int64_t>(
                6, std::llround(double(options.target_faces) * found.area[k] / std::max(total_area, 1e-300)));
        // No more handles than the data show: the fill-up may merge loops only up to the piece's
        // estimated genus, and not at all when it cannot be estimated (a scan with holes).
        const auto estimate_start = std::chrono::steady_clock::now();
        progress.begin("genus_estimate");  // a stage of its own: the progress callback can cancel it
        const GenusEstimate estimate = estimate_genus(pts, found.spacing);
        progress.end();
        estimate_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - estimate_start).count();
        // (No warning then: most real scans are open somewhere, and genus 0 is the paper's answer.)
        inner.fill_max_merges = std::max<int64_t>(0, estimate.genus);
        if (estimate.genus >= 0) estimated = std::max<int64_t>(0, estimated) + estimate.genus;
        Report r;
        Mesh m;
        try {
            m = quad_mesh(pv, inner, progress_fn, r);
        } catch (const InvalidInput& e) {  // a degenerate piece (a line of debris, ...): drop it
            if (found.pieces.size() == 1) throw;
            ++report.pieces_dropped;
            report.debris_points += int64_t(piece.size());
            report.warnings.push_back("dropped a piece of " + std::to_string(piece.size()) + " points: " + e.what());
            continue;
        }
        const int32_t offset = int32_t(out.vertices.size());
        for (const Vec3& p : m.vertices) out.vertices.push_back(local.to_world(p));
        for (const Quad& q : m.quads) out.quads.push_back({q[0] + offset, q[1] + offset, q[2] + offset, q[3] + offset});
        report.points += r.points;
        report.leaves += r.leaves;
        report.tiles += r.tiles;
        report.leaf_plane_fallbacks += r.leaf_plane_fallbacks;
        report.leaf_clipped += r.leaf_clipped;
        report.interconnect_relaxed += r.interconnect_relaxed;
        report.interconnect_pieces += r.interconnect_pieces;
        report.fillup_off_surface += r.fillup_off_surface;
        report.fillup_pieces_joined += r.fillup_pieces_joined;
        report.fillup_relaxed += r.fillup_relaxed;
        report.fillup_split_vertices += r.fillup_split_vertices;
        report.fillup_unsupported += r.fillup_unsupported;
        report.bridges_split += r.bridges_split;
        report.bridges_merged += r.bridges_merged;
        missing += std::max<int64_t>(0, estimate.genus - r.bridges_merged);
        report.singularity_rotations += r.singularity_rotations;
        report.singularity_vertex_rotations += r.singularity_vertex_rotations;
        report.singularity_collapses += r.singularity_collapses;
        report.singularity_doublets += r.singularity_doublets;
        report.singularity_unfolded += r.singularity_unfolded;
        report.tiles_reversed += r.tiles_reversed;
        report.untangled_regions += r.untangled_regions;
        report.folded_faces += r.folded_faces;
        report.unfolded_regions += r.unfolded_regions;
        report.reconnected_edges += r.reconnected_edges;
        report.corners_bad_before += r.corners_bad_before;
        report.corners_bad_after += r.corners_bad_after;
        report.smoothing_reverted += r.smoothing_reverted;
        report.subdivision_reverted += r.subdivision_reverted;
        report.flipped_outward = report.flipped_outward || r.flipped_outward;
        for (const auto& [stage, s] : r.seconds) {
            if (stage == "total") continue;
            const std::string& name = stage;  // clang 14 (C++17) cannot capture a structured binding
            auto it = std::find_if(seconds.begin(), seconds.end(), [&](const auto& e) { return e.first == name; });
            if (it == seconds.end())
                seconds.emplace_back(stage, s);
            else
                it->second += s;
        }
        for (const std::string& w : r.warnings)
            if (std::find(report.warnings.begin(), report.warnings.end(), w) == report.warnings.end())
                report.warnings.push_back(w);
    }
    if (out.quads.empty()) {
        // No piece could be meshed on its own (each degenerate: points duplicated many times over,
        // a flat or line-like cloud broken up): the whole cloud as one closed surface, as
        // topology="sphere" meshes it; that raises only when the cloud itself is unusable.
        const int64_t pieces = int64_t(found.pieces.size()) + found.dropped_pieces;
        Options whole = options;
        whole.topology_auto = false;
        Report r;
        Mesh m = quad_mesh(view, whole, progress_fn, r);
        r.components = 1;
        r.warnings.push_back("topology='auto' could mesh none of the cloud's " + std::to_string(pieces) +
                             " pieces on its own; meshed it as one closed surface, as topology='sphere' does");
        report = std::move(r);
        return m;
    }
    report.genus_estimate = estimated;
    // Too coarse for a thin handle: say so, with what to change (the mesh is still closed, genus lower).
    if (missing > 0)
        report.warnings.push_back("the samples show " + std::to_string(estimated) +
                                  (estimated == 1 ? " handle" : " handles") + " but the mesh has " +
                                  std::to_string(estimated - missing) + " at this resolution: raise target_faces " +
                                  "(or lower leaf_size) so that thin handles get several faces around");
    if (found.dropped_pieces)
        report.warnings.push_back("dropped " + std::to_string(found.dropped_points) + " points in " +
                                  std::to_string(found.dropped_pieces) + " pieces too small to mesh (outliers, debris)");
    seconds.insert(seconds.begin() + 1, {"genus_estimate", estimate_seconds});
    const MeshCheck check = check_mesh(out);
    report.components = check.components;
    report.genus = check.genus >= 0 ? check.genus : -1;
    report.vertices = int64_t(out.vertices.size());
    report.faces = int64_t(out.quads.size());
    seconds.emplace_back("total", std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    report.seconds = std::move(seconds);
    return out;
}

}  // namespace scanquad
