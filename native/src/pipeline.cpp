#include "pipeline.h"

#include "components.h"
#include "corners.h"
#include "exceptions.h"
#include "fillup.h"
#include "input.h"
#include "interconnect.h"
#include "kdtree.h"
#include "leaf_fit.h"
#include "mesh_check.h"
#include "orientation.h"
#include "reconnect.h"
#include "self_intersection.h"
#include "singularity.h"
#include "smoothing.h"
#include "subdivision.h"
#include "surface_graph.h"
#include "tiles.h"
#include "untangle.h"
#include "vertex_faces.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>

namespace scanquad {
namespace {

// Drops the vertices no quad uses; `bounds` (one per vertex, or empty) follow.
void drop_unused_vertices(Mesh& mesh, std::vector<Box3>& bounds) {
    std::vector<int32_t> index(mesh.vertices.size(), -1);
    for (const Quad& q : mesh.quads)
        for (int32_t v : q) index[size_t(v)] = 0;
    std::vector<Vec3> vertices;
    std::vector<Box3> boxes;
    for (size_t v = 0; v < index.size(); ++v) {
        if (index[v] < 0) continue;
        index[v] = int32_t(vertices.size());
        vertices.push_back(mesh.vertices[v]);
        if (!bounds.empty()) boxes.push_back(bounds[v]);
    }
    for (Quad& q : mesh.quads)
        for (int32_t& v : q) v = index[size_t(v)];
    mesh.vertices = std::move(vertices);
    bounds = std::move(boxes);
}

class StageClock {
public:
    StageClock(Report& report, Progress& progress) : report_(report), progress_(progress) {}
    void begin(const char* stage) {
        stage_ = stage;
        start_ = std::chrono::steady_clock::now();
        progress_.begin(stage);
    }
    // A stage run again (the joining, tried on the same tiles) adds to its first entry.
    void end() {
        const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
        const auto it = std::find_if(report_.seconds.begin(), report_.seconds.end(),
                                     [&](const auto& e) { return e.first == stage_; });
        if (it == report_.seconds.end())
            report_.seconds.emplace_back(stage_, s);
        else
            it->second += s;
        total_ += s;
        progress_.end();
    }
    double total() const { return total_; }

private:
    Report& report_;
    Progress& progress_;
    const char* stage_ = "";
    std::chrono::steady_clock::time_point start_;
    double total_ = 0.0;
};

constexpr double kSimplifyMargin = 0.3;  // extra tiles built for the singularity reduction to collapse
constexpr int64_t kSimplifyTiles = 8;
// Before a subdivision, operations may leave base corners down to sine -0.3 (about 17 degrees
// reflex): the refinement, projection and smoothing repair most of them (bench: valence 4 +2.5 points).
constexpr double kCornerFloor = -0.3;
// Faces at more than 70 degrees to the samples' normal count as a pleat's for its second pass (the
// clean torus at 3000 faces, seed 7: the bad quads of a pleat that is not folded stand at 67 and 82 degrees).
constexpr double kSteepCosine = 0.34;
// surface_adjacency: the construction's samples at most (an even subsample beyond): the graph
// stays finer than a 100k-point cloud's, and its cost bounded (issue 23: more points are never worse).
constexpr size_t kSurfaceSamples = 400000;

void check_options(const Options& o) {
    if (o.target_faces < 0) throw InvalidInput("target_faces must be positive (or 0 to use leaf_size)");
    if (o.target_faces > 0 && o.target_faces < 6)
        throw InvalidInput("target_faces must be at least 6 (the smallest closed quad mesh is a cube)");
    if (o.leaf_size < 1) throw InvalidInput("leaf_size must be at least 1");
    if (o.rectify_iterations < 0) throw InvalidInput("rectify_iterations must be 0 or more");
    if (o.smooth_iterations < 0) throw InvalidInput("smooth_iterations must be 0 or more");
    if (o.subdivision_levels < 0 || o.subdivision_levels > 3) throw InvalidInput("subdivision_levels must be 0 to 3");
    if (o.align_depth < 0 || o.align_depth > 16) throw InvalidInput("align_depth must be 0 to 16");
    if (o.threads < 0 || o.threads > 64) throw InvalidInput("threads must be 0 (all cores) to 64");
    if (!(o.fill_weight_phi >= 0.0) || !(o.fill_weight_theta >= 0.0) ||
        std::abs(o.fill_weight_phi + o.fill_weight_theta - 1.0) > 1e-9)
        throw InvalidInput("the fill-up weights must be non-negative and sum to 1");
    if (!(o.interconnect_lambda >= 1.0 && o.interconnect_lambda <= 10.0))
        throw InvalidInput("interconnect_lambda must be between 1 and 10");
    if (!(o.fill_weight_size >= 0.0 && o.fill_weight_size <= 100.0))
        throw InvalidInput("fill_weight_size must be between 0 and 100");
    if (!(o.fill_weight_data >= 0.0 && o.fill_weight_data <= 100.0))
        throw InvalidInput("fill_weight_data must be between 0 and 100");
}

// The samples' mean distance to `mesh` as unfold_pleats judges it (an even subsample of at most 200000).
double unfold_check_distance(const SampleSurface& surface, const Mesh& mesh) {
    return surface_distance(even_subsample(surface.samples(), 200000), mesh).mean;
}

// The last relaxation and the corner repair may leave bad quads at folds the untangling could not
// open (pleats no disk holds: an annulus about a torus's inner ring). Those folds (with
// `steep_cosine` above 0, also faces standing steeply across the surface) are relaxed on the
// samples in larger regions (unfold_on_samples), untangled, the corners repaired again (with
// `repair`), and the result replaces `mesh` if it is better. Clean tori and mugs (seeds 0-4,
// 2000-4000 faces, quality preset, axis mode): 8 bad quads in 3 of 30 runs -> 2 in 1.
void unfold_pleats(Mesh& mesh, const SampleSurface& surface, const OrientedSamples& o, const UntangleOptions& uo,
                   double steep_cosine, double max_mean_distance, bool repair, Report& report, Progress& progress) {
    const int reference_neighbors = uo.reference_neighbors;
    // The folds to open: those at a bad quad or at a face sharing a vertex with one.
    const VertexFaces around(mesh);
    std::vector<uint8_t> near(mesh.quads.size(), 0);
    for (size_t f = 0; f < mesh.quads.size(); ++f)
        if (min_corner_sine(mesh.vertices, mesh.quads[f]) < kBadCornerSine)
            for (int32_t v : mesh.quads[f])
                for (const int32_t* g = around.begin(size_t(v)); g != around.end(size_t(v)); ++g) near[size_t(*g)] = 1;
    Mesh second = mesh;
    SampleUnfoldOptions so;
    so.steep_cosine = steep_cosine;
    const SampleUnfoldStats u = unfold_on_samples(second, surface, o, near, so, &progress);
    if (u.kept == 0) return;
    // The disks the relaxation leaves folded are untangled again (the clean double torus at 4000
    // faces, seed 4: 6 folded quads -> 2 without, 0 with; its one bad quad is gone only with it).
    const UntangleStats t = untangle(second, surface, o, uo, &progress);
    // Then the repair alone (no second relaxation, a global one: the stage took 0.6-1.1 s on the
    // real scans at 2000 faces with it, 0.2-0.3 s without; the torus and mug the same).
    CornerRepairStats c;
    if (repair)
        c = repair_corners(second, surface, reference_normals(second, o.points, o.normals, reference_neighbors),
                           CornerRepairOptions(), &progress);
    const auto folded = [&](const Mesh& m) {
        int64_t n = 0;
        for (uint8_t f : folded_faces(m, reference_normals(m, o.points, o.normals, reference_neighbors))) n += f;
        return n;
    };
    // Kept with fewer bad quads, no more folded ones, and the samples' mean distance at most
    // `max_mean_distance` (the caller's: 5% above the mesh's before the first pass; the clean torus
    // above: 3.8%; the real scans' tries: 1-32%, from the relaxation's uniform weights across their
    // detail).
    const auto farther = [&] { return unfold_check_distance(surface, second) > max_mean_distance; };
    if (count_bad_quads(second) < count_bad_quads(mesh) && folded(second) <= folded(mesh) && !farther()) {
        mesh = std::move(second);
        if (repair) report.corners_bad_after = c.bad_after;
        report.unfolded_regions += u.kept;
        report.untangled_regions += t.untangled;
    }
}

// The construction up to the oriented tiles: built once, the joining may be tried on it again.
struct Tiles {
    LocalPoints local;
    std::vector<Vec3f> subsample;  // with surface_adjacency, the construction's samples beyond kSurfaceSamples
    KdTree tree;
    LeafAdjacency adjacency;       // with surface_adjacency
    std::vector<Vec3> leaves;      // vertex i is leaf i
    std::vector<Quad> quads;       // oriented (orientation.h)
    int64_t final_base_faces = 0;  // the singularity reduction's target (0: none)
    bool keep_flow = false;

    const std::vector<Vec3f>& samples() const { return subsample.empty() ? local.points : subsample; }
    const LeafAdjacency* along(const Options& o) const { return o.surface_adjacency ? &adjacency : nullptr; }
};

void warn_once(Report& report, const std::string& warning) {
    if (std::find(report.warnings.begin(), report.warnings.end(), warning) == report.warnings.end())
        report.warnings.push_back(warning);
}

LocalPoints read_points(const PointsView& view, StageClock& clock, Report& report) {
    clock.begin("input");
    LocalPoints local = prepare_points(view);
    report.points = int64_t(local.points.size());
    report.points_dropped = local.dropped;
    if (local.dropped)
        warn_once(report, "dropped " + std::to_string(local.dropped) + " points with NaN or Inf coordinates");
    clock.end();
    return local;
}

// The kd-tree, the leaf vertices and the oriented tiles (paper 3, 5.2's rectification).
Tiles build_tiles_of(LocalPoints local, const Options& options, Progress& progress, StageClock& clock, Report& report) {
    Tiles out;
    out.local = std::move(local);
    // target_faces counts the final faces: each subdivision level multiplies the base's by 4.
    const int64_t base_faces = options.target_faces > 0
        ? std::max<int64_t>(6, std::llround(double(options.target_faces) / double(int64_t(1) << (2 * options.subdivision_levels))))
        : 0;
    int64_t tiles = options.target_faces > 0 ? tiles_for_target_faces(base_faces)
                                             : tiles_for_leaf_size(report.points, options.leaf_size);
    if (4 * tiles > report.points) {
        const int64_t most = report.points / 4;
        warn_once(report, "target_faces=" + std::to_string(options.target_faces) + " needs at least " +
                              std::to_string(4 * tiles) + " points (one per vertex); meshed with " +
                              std::to_string(4 * most - 2) + " faces instead");
        tiles = most;
    }
    // With singularity reduction the tree is built finer and simplified back to the face count
    // (exact: collapses remove one face each), so collapses can choose where faces go. Meshes of
    // fewer than kSimplifyTiles tiles have too few vertices of valence 4 or more to collapse.
    // Plain adaptive mode keeps its frames' flow through the reduction; adaptive_regular trades it for
    // regular vertices with axis mode's two rules below (double tori, clean clouds: docs/benchmarks.md).
    const bool keep_flow = out.keep_flow = options.adaptive && !options.regular_reduction;
    if (options.reduce_singularities && tiles >= kSimplifyTiles) {
        out.final_base_faces = base_faces > 0 ? std::min(base_faces, 4 * tiles - 2) : 4 * tiles - 2;
        // Not when keeping the flow: there the frames already lay the quads along the shape, and the
        // extra collapses cut across that flow (bent tube: 84% of the edges aligned fell to 64%).
        // Nor along the surface: collapsing a finer base undoes where its construction put the
        // vertices (CGAL's fandisk, quality preset: Hausdorff 3.5% with the margin, 1.4% without).
        const double margin = keep_flow || options.surface_adjacency ? 0.0 : kSimplifyMargin;
        tiles = std::min(report.points / 4, std::max(tiles, int64_t(std::ceil(double(tiles) * (1.0 + margin)))));
    }

    // The construction's samples: all, or with surface_adjacency at most kSurfaceSamples of them.
    if (options.surface_adjacency && out.local.points.size() > kSurfaceSamples)
        out.subsample = even_subsample(out.local.points, kSurfaceSamples);
    std::vector<Vec3f>& tree_points = out.subsample.empty() ? out.local.points : out.subsample;
    SampleGraph graph;
    if (options.surface_adjacency) {
        clock.begin("surface_graph");
        SampleGraphOptions go;
        go.threads = options.threads;
        graph = sample_graph(tree_points, go);
        clock.end();
    }

    clock.begin("kdtree");
    KdTreeOptions tree_options;
    tree_options.adaptive = options.adaptive;
    tree_options.align_depth = options.align_depth;
    tree_options.threads = options.threads;
    std::vector<float> weights;
    if (options.surface_adjacency) {
        tree_options.graph = &graph;
        // Curved and thin parts get more of the fixed tile budget: weight grows with a leaf's bend
        // beyond half a radian, up to 8 times a region's share by area (a leaf's size goes with the
        // inverse square root of its weight, so this bounds the bend less than the squared weight
        // would; that one starves the flat regions: docs/benchmarks.md, "One sampling is one draw").
        weights = curvature_weights(tree_points, graph, tiles, 0.5, 8.0);
        tree_options.weights = &weights;
    }
    out.tree = build_kdtree(tree_points, tiles, tree_options, &progress);
    const KdTree& tree = out.tree;
    clock.end();

    clock.begin("leaf_fit");
    LeafFitStats fit_stats;
    out.leaves = fit_leaves(tree_points, tree, fit_stats, &progress, options.threads);
    report.leaves = int64_t(out.leaves.size());
    report.tiles = tiles;
    report.leaf_plane_fallbacks = fit_stats.plane_fallbacks;
    report.leaf_clipped = fit_stats.clipped;
    clock.end();

    clock.begin("tiles");
    if (options.surface_adjacency) out.adjacency = leaf_adjacency(renumber(graph, tree.order), tree);
    graph = SampleGraph();  // its memory is not needed past here
    out.quads = build_tiles(tree, out.leaves, out.along(options));
    if (options.rectify_iterations > 0) {
        std::vector<Eigen::Matrix3d> frames;  // adaptive: each tile's own axes (empty: world axes)
        const std::vector<Eigen::AlignedBox3d> bounds = tile_frame_bounds(tree_points, tree, frames);
        // Adaptive mode: the frames' boxes may be loose across thin parts (tiles.h); axis mode keeps
        // the paper's boxes alone.
        std::vector<PrincipalBox> principal;
        if (options.adaptive) principal = tile_principal_boxes(tree_points, tree);
        rectify_tiles(out.leaves, out.quads, options.rectify_iterations, &bounds, &frames,
                      principal.empty() ? nullptr : &principal, &progress);
    }
    clock.end();

    // Tiles oriented first (orientation.h); the paper's per-join flip then has nothing to decide.
    clock.begin("orient_tiles");
    OrientationOptions orientation;
    orientation.threads = options.threads;
    report.tiles_reversed = orient_tiles(tree_points, tree, out.leaves, out.quads, orientation);
    clock.end();

    return out;
}

// The interconnection and the fill-up on `tiles` (paper 4.1, 4.2). Along the surface, when the
// base falls into several pieces, `apart` is set and the mesh is left as the fill-up made it.
// `lone`: the tiles left out (drop_lone); their vertices are dropped, the samples' boxes in `bounds`.
Mesh join_tiles(const Tiles& tiles, const Options& options, bool reverse_pieces, bool drop_lone, Progress& progress,
                StageClock& clock, Report& report, int64_t& lone, std::vector<Box3>& bounds, bool& apart) {
    const LeafAdjacency* along = tiles.along(options);
    clock.begin("interconnect");
    InterconnectOptions ic;
    ic.lambda = options.interconnect_lambda;
    ic.keep_orientation = true;
    ic.adjacency = along;
    ic.reverse_pieces = reverse_pieces;
    Mesh mesh;
    mesh.vertices = tiles.leaves;
    InterconnectResult joined = interconnect(tiles.tree, mesh.vertices, tiles.quads, ic, &progress);
    report.interconnect_relaxed = joined.relaxed;
    lone = along && drop_lone ? drop_lone_tiles(joined, int64_t(tiles.quads.size())) : 0;
    if (along) report.interconnect_pieces = int64_t(joined.loops.size());
    mesh.quads = std::move(joined.quads);
    clock.end();

    clock.begin("fillup");
    FillUpOptions fo;
    fo.weight_phi = options.fill_weight_phi;
    fo.weight_theta = options.fill_weight_theta;
    fo.weight_size = options.fill_weight_size;
    fo.weight_data = options.fill_weight_data;
    fo.bridges = options.fill_bridges;
    fo.max_merges = options.fill_max_merges;
    if (fo.weight_data > 0.0 || fo.bridges) fo.samples = &tiles.samples();
    fo.adjacency = along;
    const FillUpStats fill = fill_up(mesh, joined.loops, fo, &progress);
    report.fillup_relaxed = fill.relaxed;
    report.fillup_off_surface = fill.surface_relaxed;
    report.fillup_pieces_joined = fill.pieces_joined;
    report.fillup_split_vertices = fill.split_vertices;
    report.fillup_unsupported = fill.unsupported;
    report.bridges_split = fill.bridges_split;
    report.bridges_merged = fill.bridges_merged;
    report.genus = fill.bridges_merged;
    clock.end();
    // The vertices of tiles left out: dropped, with the samples' boxes taken first (vertex i is
    // leaf i until then).
    bounds.clear();
    if (lone > 0) {
        bounds = sample_bounds(tiles.samples(), tiles.tree, mesh);
        drop_unused_vertices(mesh, bounds);
    }
    if (along) {
        const int64_t components = check_mesh(mesh).components;
        if (components > 1) {
            report.interconnect_pieces = components;
            apart = true;
            return mesh;
        }
    }
    if (fill.split_vertices)
        report.warnings.push_back("the fill-up finished " + std::to_string(fill.split_vertices) +
                                  " loop(s) with one extra vertex each");
    return mesh;
}

// The mesh optimisation (paper 5.2 and beyond), in the local frame of the samples, then the mesh
// to the world and outward.
void finish_mesh(Mesh& mesh, const Tiles& tiles, const Options& options, int64_t lone, std::vector<Box3> early_bounds,
                 Progress& progress, StageClock& clock, Report& report) {
    std::unique_ptr<SampleSurface> surface;
    std::vector<Box3> bounds;
    if (options.reduce_singularities || options.untangle || options.repair_corners || options.reconnect_bad_quads ||
        options.smooth_iterations > 0 || (options.subdivision_levels > 0 && options.project_subdivision)) {
        clock.begin("sample_index");
        surface = std::make_unique<SampleSurface>(tiles.local.points);
        bounds = lone > 0 ? std::move(early_bounds) : sample_bounds(tiles.samples(), tiles.tree, mesh);
        clock.end();
    }
    // The samples' orientation depends on the samples only: computed once for the reduction, both
    // untangling passes and the corner repair.
    UntangleOptions uo;
    uo.threads = options.threads;
    std::unique_ptr<OrientedSamples> oriented;
    const auto oriented_once = [&]() -> const OrientedSamples& {
        if (!oriented) oriented = std::make_unique<OrientedSamples>(oriented_samples(*surface, uo));
        return *oriented;
    };
    if (options.reduce_singularities) {
        clock.begin("singularities");
        SingularityOptions so;
        so.oriented = &oriented_once();
        so.reference_neighbors = uo.reference_neighbors;
        so.target_faces = tiles.final_base_faces;
        so.no_new_intersections = options.surface_adjacency;
        // Not when keeping the flow: the operations it allows cut across it (bent tube: 83% -> 75% aligned).
        if (options.subdivision_levels > 0 && !tiles.keep_flow) so.corner_floor = kCornerFloor;
        const SingularityStats s = reduce_singularities(mesh, *surface, bounds, so, &progress);
        report.singularity_rotations = s.rotations;
        report.singularity_vertex_rotations = s.vertex_rotations;
        report.singularity_collapses = s.collapses;
        report.singularity_doublets = s.doublets;
        report.singularity_unfolded = s.folded_before - s.folded_after;
        if (s.reverted) report.warnings.push_back("the singularity reduction was undone: its result failed the mesh check");
        clock.end();
    }
    const auto untangle_mesh = [&] {
        const UntangleStats u = untangle(mesh, *surface, oriented_once(), uo, &progress);
        report.untangled_regions += u.untangled;
        report.folded_faces += u.folded_before;
    };
    if (options.untangle) {
        clock.begin("untangle");
        const std::vector<Vec3> before = mesh.vertices;
        untangle_mesh();
        if (options.surface_adjacency) revert_new_intersections(mesh, before);
        clock.end();
    }
    if (options.smooth_iterations > 0) {
        clock.begin("smoothing");
        SmoothingOptions so;
        so.iterations = options.smooth_iterations;
        so.own_sheet = so.no_new_intersections = options.surface_adjacency;
        report.smoothing_reverted = smooth_constrained(mesh, *surface, bounds, so, &progress).reverted;
        clock.end();
    }
    if (options.subdivision_levels > 0) {
        clock.begin("subdivision");
        Mesh refined;
        if (!subdivide_catmull_clark(mesh, options.subdivision_levels, refined)) {
            report.warnings.push_back("OpenSubdiv refused the mesh; it is returned without subdivision");
        } else {
            mesh = std::move(refined);
            const std::vector<Vec3> limit = mesh.vertices;
            if (options.project_subdivision) {
                for (int round = 0; round < 3; ++round)  // MLS projection converges in a few steps
                    report.subdivision_reverted += project_onto_samples(mesh, *surface, 1.0, &progress, options.surface_adjacency).reverted;
                // Catmull-Clark and the projection fold some refined faces again (bunny: the share of
                // inward quads 5.2% -> 5.0% with this second pass); untangled before the relaxation.
                if (options.untangle) untangle_mesh();
                // The projection can pinch the refined faces: they are relaxed on the scan as the base was
                // (no leaf boxes at this level: the projection keeps them on the samples).
                if (options.smooth_iterations > 0) {
                    SmoothingOptions so;
                    so.iterations = options.smooth_iterations;
                    so.own_sheet = so.no_new_intersections = options.surface_adjacency;
                    report.smoothing_reverted +=
                        smooth_constrained(mesh, *surface, std::vector<Box3>(mesh.vertices.size()), so, &progress).reverted;
                }
                if (options.surface_adjacency) revert_new_intersections(mesh, limit);
            }
        }
        clock.end();
    }

    if (options.repair_corners) {
        clock.begin("corners");
        const OrientedSamples& o = oriented_once();
        const std::vector<Vec3> before = mesh.vertices;
        const CornerRepairStats c = repair_corners(
            mesh, *surface, reference_normals(mesh, o.points, o.normals, uo.reference_neighbors), CornerRepairOptions(), &progress);
        if (options.surface_adjacency) revert_new_intersections(mesh, before);
        report.corners_bad_before = c.bad_before;
        report.corners_bad_after = c.bad_after;
        clock.end();
    }
    if (options.untangle && options.unfold_pleats && count_bad_quads(mesh) > 0) {
        clock.begin("unfold");
        // The folds first; where bad quads remain, also the faces standing steeply across the
        // surface: pleats whose middle band is not folded. Each pass is kept only if it is better,
        // and both together leave the samples at most 5% farther.
        const double max_mean = 1.05 * unfold_check_distance(*surface, mesh);
        const std::vector<Vec3> before = mesh.vertices;
        for (const double steep : {0.0, kSteepCosine})
            if (count_bad_quads(mesh) > 0)
                unfold_pleats(mesh, *surface, oriented_once(), uo, steep, max_mean, options.repair_corners, report,
                              progress);
        if (options.surface_adjacency) revert_new_intersections(mesh, before);
        clock.end();
    }
    // Last, what moving vertices left: bad quads whose connectivity forces them (reconnect.h). Clean
    // tori, double tori and mugs (10 seeds, 2000-4000 faces, quality preset): 5 bad quads in 5 of 90
    // runs -> none.
    if (options.reconnect_bad_quads && count_bad_quads(mesh) > 0) {
        clock.begin("reconnect");
        // Rotations only where moving vertices does not help: without repair_corners the corners
        // are repaired first (the raw bunny: 306 bad quads -> 54 before the rotations).
        if (!options.repair_corners) {
            const OrientedSamples& o = oriented_once();
            repair_corners(mesh, *surface, reference_normals(mesh, o.points, o.normals, uo.reference_neighbors),
                           CornerRepairOptions(), &progress);
        }
        ReconnectOptions ro;
        ro.reference_neighbors = uo.reference_neighbors;
        ro.no_new_intersections = options.surface_adjacency;
        const ReconnectStats r = reconnect_bad_quads(mesh, *surface, oriented_once(), ro, &progress);
        report.reconnected_edges = r.kept;
        if (r.reverted)
            report.warnings.push_back("the reconnection of bad quads was undone: it left the samples more than 5% farther");
        if (options.repair_corners) report.corners_bad_after = r.bad_after;
        clock.end();
    }

    clock.begin("orient");
    for (Vec3& p : mesh.vertices) p = tiles.local.to_world(p);
    report.flipped_outward = orient_outward(mesh);
    clock.end();
}

// One run: tiles, joining, finishing (no retries).
Mesh quad_mesh_plain(const PointsView& view, const Options& options, Progress& progress, StageClock& clock,
                     Report& report) {
    const Tiles tiles = build_tiles_of(read_points(view, clock, report), options, progress, clock, report);
    int64_t lone = 0;
    std::vector<Box3> bounds;
    bool apart = false;
    Mesh mesh = join_tiles(tiles, options, false, false, progress, clock, report, lone, bounds, apart);
    finish_mesh(mesh, tiles, options, lone, std::move(bounds), progress, clock, report);
    return mesh;
}

}  // namespace

Mesh quad_mesh(const PointsView& view, const Options& options, const ProgressFn& progress_fn, Report& report) {
    check_options(options);
    if (options.topology_auto) return quad_mesh_components(view, options, progress_fn, report);
    Progress progress(progress_fn);
    StageClock clock(report, progress);
    Mesh mesh;
    if (!options.surface_adjacency) {
        mesh = quad_mesh_plain(view, options, progress, clock, report);
    } else {
        // Along the surface, the tiles' orientation first: reversing a piece to join it is right less
        // often than the tiles (quality preset, 8000 faces, seed 0, the base at 2000 faces: cow
        // Hausdorff 11.9% with reversals, 4.2% without; elk 7.7% and 1.9%). Only when without
        // reversals the base falls into several closed meshes (armadillo, hand) are they allowed;
        // when even then, the tiles the interconnection joined to nothing are left out (dino: five
        // lone tiles on its soles, each closed on itself, Hausdorff 6.65% -> 2.43%); and when even
        // then (repeated points, a needle, text: each part's links too few), the paper's construction
        // closes the samples as one, as before surface_adjacency. The tiles are built once for
        // the three joinings.
        const Tiles tiles = build_tiles_of(read_points(view, clock, report), options, progress, clock, report);
        bool apart = true;
        int64_t pieces = 0;
        // Each joining: (pieces may be reversed, lone tiles left out).
        const std::pair<bool, bool> attempts[] = {{false, false}, {true, false}, {false, true}};
        for (const auto& [reverse, drop_lone] : attempts) {
            int64_t lone = 0;
            std::vector<Box3> bounds;
            apart = false;
            mesh = join_tiles(tiles, options, reverse, drop_lone, progress, clock, report, lone, bounds, apart);
            if (!apart) {
                finish_mesh(mesh, tiles, options, lone, std::move(bounds), progress, clock, report);
                break;
            }
            pieces = report.interconnect_pieces;
        }
        if (apart) {
            // The paper's construction from the samples as given (the tiles reordered them).
            Options paper = options;
            paper.surface_adjacency = false;
            mesh = quad_mesh_plain(view, paper, progress, clock, report);
            report.interconnect_pieces = pieces;  // the report says so; nothing for the user to do
        }
    }
    report.vertices = int64_t(mesh.vertices.size());
    report.faces = int64_t(mesh.quads.size());
    report.seconds.emplace_back("total", clock.total());
    return mesh;
}

}  // namespace scanquad
