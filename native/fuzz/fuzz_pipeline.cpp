// libFuzzer harness of scanquad::quad_mesh: a fuzzed cloud (float32/float64, odd strides, negative
// row stride, NaN/Inf, duplicates, degenerate shapes, huge offsets and tiny scales) with fuzzed
// options (in and out of their ranges) and a progress callback that may cancel at any call.
//
// Every run must either return a mesh that passes every guarantee of SPEC.md (checked with
// scanquad::check_mesh: quads only, every vertex used, finite, watertight, manifold, oriented,
// outward, genus 0, one component; deterministic when run twice) or throw InvalidInput or
// Cancelled. Anything else is a finding: the harness traps. The mesh's self-intersections are
// counted too (not a guarantee): the listed pairs must be ordered, share no vertex, and be the
// same on one thread and on three.
//
// Input layout (bytes run out -> zeros): flags, option recipe, point recipe, point edits.
#include "fuzz_bytes.h"

#include "exceptions.h"
#include "mesh_check.h"
#include "pipeline.h"
#include "self_intersection.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <exception>
#include <limits>
#include <string>
#include <vector>

using namespace scanquad;
using scanquad::fuzz::Bytes;
using scanquad::fuzz::finding;
using scanquad::fuzz::Mix;

namespace {

constexpr int64_t kMaxPoints = 2000;

int64_t fuzz_target_faces(Bytes& in) {
    const uint8_t mode = in.u8();
    switch (mode % 8) {
        case 0: case 1: case 2: return 0;                       // use leaf_size
        case 3: return int64_t(in.u64());                       // anything, also negative and huge
        case 4: return int64_t(in.u8()) - 8;                    // around the lower bound 6
        default: return 6 + int64_t(in.u16() % 3000);
    }
}

int64_t fuzz_leaf_size(Bytes& in) {
    const uint8_t mode = in.u8();
    switch (mode % 8) {
        case 7: return int64_t(in.u64());
        case 6: return int64_t(in.u8()) - 4;
        default: return 1 + int64_t(in.u16() % 400);
    }
}

int fuzz_small_count(Bytes& in, int in_range_max) {
    const uint8_t mode = in.u8();
    switch (mode % 16) {
        case 13: return -1 - int(in.u8());
        case 14: return std::numeric_limits<int>::min();
        case 15: return in_range_max + 1 + int(in.u8() % 4);
        default: return (mode / 16) % (in_range_max + 1);
    }
}

double fuzz_double(Bytes& in, double lo, double hi, double fallback) {
    const uint8_t mode = in.u8();
    switch (mode % 8) {
        case 3: return in.raw_f64();  // NaN, Inf, denormals, anything
        case 4: return lo - in.unit() * (hi - lo + 1.0);
        case 5: return hi + in.unit() * (hi - lo + 1.0);
        case 6: case 7: return lo + in.unit() * (hi - lo);
        default: return fallback;
    }
}

Options fuzz_options(Bytes& in) {
    Options o;
    o.target_faces = fuzz_target_faces(in);
    o.leaf_size = fuzz_leaf_size(in);
    // Rectification is bounded here: the API has no upper bound and rectify does no progress
    // calls, so 10^9 rounds would only be a (reported) hang, not something to fuzz for.
    o.rectify_iterations = fuzz_small_count(in, 6);
    o.smooth_iterations = fuzz_small_count(in, 6);
    o.subdivision_levels = fuzz_small_count(in, 3);
    const uint8_t bits = in.u8();
    o.adaptive = (bits & 3) == 0;
    o.reduce_singularities = bits & 4;
    o.project_subdivision = !(bits & 8);
    o.topology_auto = (bits & 0x30) == 0x30;
    o.fill_bridges = (bits & 0xC0) == 0xC0;
    o.align_depth = fuzz_small_count(in, 16);
    o.threads = fuzz_small_count(in, 4);
    o.fill_weight_size = fuzz_double(in, 0.0, 100.0, 0.0);
    o.fill_weight_data = fuzz_double(in, 0.0, 100.0, 0.0);
    const uint8_t w = in.u8();
    // The position-only stages take the weight byte's spare bits (the corpus keeps its layout).
    o.untangle = w & 4;
    o.repair_corners = w & 8;
    o.unfold_pleats = w & 16;
    o.regular_reduction = w & 32;
    o.reconnect_bad_quads = w & 64;
    if (w % 4 == 1) {
        o.fill_weight_phi = in.unit();
        o.fill_weight_theta = 1.0 - o.fill_weight_phi;
    } else if (w % 4 == 2) {
        o.fill_weight_phi = fuzz_double(in, 0.0, 1.0, 0.5);
        o.fill_weight_theta = fuzz_double(in, 0.0, 1.0, 0.5);
    }
    o.interconnect_lambda = fuzz_double(in, 1.0, 10.0, 4.0);
    return o;
}

// One point of a shape recipe, in the unit box.
Vec3 shape_point(int shape, Mix& mix, int64_t i, int64_t n) {
    auto on_sphere = [&]() {
        for (;;) {
            const Vec3 p(mix.range(-1, 1), mix.range(-1, 1), mix.range(-1, 1));
            const double len = p.norm();
            if (len > 1e-3 && len <= 1.0) return Vec3(p / len);
        }
    };
    switch (shape) {
        case 1: return on_sphere();
        case 2: return Vec3(mix.range(-1, 1), mix.range(-1, 1), 0.0);                    // a plane
        case 3: { const double t = mix.range(-1, 1); return Vec3(t, 2 * t, -t); }         // a line
        case 4: {                                                                          // two far clusters
            const Vec3 p = 0.01 * on_sphere();
            return i % 2 ? Vec3(p + Vec3(1e6, 0, 0)) : p;
        }
        case 5: {                                                                          // few distinct points
            Mix few(uint64_t(i % 3) + 1);
            return Vec3(few.range(-1, 1), few.range(-1, 1), few.range(-1, 1));
        }
        case 6: return on_sphere().cwiseProduct(Vec3(1000.0, 1.0, 1.0));                // a needle
        case 7: {                                                                          // a cube surface
            Vec3 p(mix.range(-1, 1), mix.range(-1, 1), mix.range(-1, 1));
            p[int(i % 3)] = (i / 3) % 2 ? 1.0 : -1.0;
            return p;
        }
        default: {                                                                         // a sphere with outliers
            if (i < n / 2) return on_sphere();
            return Vec3(mix.range(-2, 2), mix.range(-2, 2), mix.range(-2, 2));
        }
    }
}

double special_value(uint8_t kind, const std::vector<double>& coords, Bytes& in) {
    switch (kind % 10) {
        case 0: return std::numeric_limits<double>::quiet_NaN();
        case 1: return std::numeric_limits<double>::infinity();
        case 2: return -std::numeric_limits<double>::infinity();
        case 3: return 1e300;
        case 4: return std::numeric_limits<double>::denorm_min();
        case 5: return 0.0;
        case 6: return -0.0;
        case 7: return std::numeric_limits<float>::max();
        case 8: return coords.empty() ? 0.0 : coords[in.u16() % coords.size()];  // a duplicate coordinate
        default: return in.raw_f64();
    }
}

// The cloud, as #n by 3 float64 coordinates (before the layout is chosen).
std::vector<double> fuzz_cloud(Bytes& in, bool float32) {
    const int shape = in.u8() % 9;
    const int64_t n = int64_t(in.u16()) % (kMaxPoints + 1);
    std::vector<double> c;
    if (shape == 0) {  // raw bytes as coordinates
        const int64_t rows = std::min<int64_t>(n, int64_t(in.remaining() / (float32 ? 12 : 24)));
        c.resize(size_t(3 * rows));
        for (double& x : c) x = float32 ? double(in.raw_f32()) : in.raw_f64();
        return c;
    }
    Mix mix(in.u32());
    const double scale = std::pow(10.0, double(int(in.u8() % 25) - 12));      // 1e-12 .. 1e12
    const double offset = (in.u8() % 4 == 0) ? std::pow(10.0, double(in.u8() % 13)) : 0.0;  // up to 1e12
    const double noise = (in.u8() % 4 == 0) ? 1e-6 : 0.0;
    c.resize(size_t(3 * n));
    for (int64_t i = 0; i < n; ++i) {
        const Vec3 p = shape_point(shape, mix, i, n);
        for (int k = 0; k < 3; ++k) c[size_t(3 * i + k)] = offset + scale * (p[k] + noise * mix.range(-1, 1));
    }
    // Repeat the whole cloud (every point duplicated) some times.
    const int repeat = in.u8() % 8 == 0 ? 1 + in.u8() % 8 : 1;
    if (repeat > 1 && int64_t(c.size()) * repeat <= 3 * kMaxPoints * 4) {
        const std::vector<double> one = c;
        for (int r = 1; r < repeat; ++r) c.insert(c.end(), one.begin(), one.end());
    }
    // Edits: (index, kind) pairs set single coordinates to special values.
    const int edits = in.u8() % 16;
    for (int e = 0; e < edits && !c.empty(); ++e) {
        const size_t at = in.u16() % c.size();
        c[at] = special_value(in.u8(), c, in);
    }
    return c;
}

// Lays the cloud out in memory as a numpy array could be: float32/float64, padded columns and
// rows, negative row stride (a reversed view). `storage` owns the bytes.
PointsView layout(const std::vector<double>& c, bool float32, uint8_t shape, std::vector<unsigned char>& storage) {
    const std::ptrdiff_t elem = float32 ? 4 : 8;
    const std::ptrdiff_t col = elem * (1 + (shape & 1));          // every other column
    const std::ptrdiff_t row = 3 * col + elem * ((shape >> 1) & 3); // padded rows
    const bool reversed = (shape >> 3) & 1;
    const std::ptrdiff_t n = std::ptrdiff_t(c.size() / 3);
    storage.assign(size_t(std::max<std::ptrdiff_t>(1, n * row)), 0xAB);
    for (std::ptrdiff_t i = 0; i < n; ++i) {
        unsigned char* r = storage.data() + (reversed ? (n - 1 - i) : i) * row;
        for (int k = 0; k < 3; ++k) {
            if (float32) {
                const float f = float(c[size_t(3 * i + k)]);
                std::memcpy(r + k * col, &f, 4);
            } else {
                std::memcpy(r + k * col, &c[size_t(3 * i + k)], 8);
            }
        }
    }
    PointsView v;
    v.data = reversed && n > 0 ? storage.data() + (n - 1) * row : storage.data();
    v.count = n;
    v.row_stride = reversed ? -row : row;
    v.col_stride = col;
    v.is_float32 = float32;
    return v;
}

void check_guarantees(const Mesh& mesh, const Report& report, bool sphere_topology) {
    const MeshCheck c = check_mesh(mesh);
    char detail[512];
    std::snprintf(detail, sizeof detail,
                  "(V=%lld F=%lld boundary=%lld nonmanifold_e=%lld nonmanifold_v=%lld misoriented=%lld "
                  "degenerate=%lld unused=%lld nonfinite=%lld components=%lld genus=%lld euler=%lld vol=%g)",
                  (long long)c.vertices, (long long)c.faces, (long long)c.boundary_edges,
                  (long long)c.nonmanifold_edges, (long long)c.nonmanifold_vertices, (long long)c.misoriented_edges,
                  (long long)c.degenerate_faces, (long long)c.unused_vertices, (long long)c.nonfinite_vertices,
                  (long long)c.components, (long long)c.genus, (long long)c.euler, c.signed_volume);
    if (!c.quads_only) finding("guarantee 1 broken: a face with repeated or out-of-range vertices", detail);
    if (!c.all_vertices_used) finding("guarantee 1 broken: an unused vertex", detail);
    if (!c.finite) finding("guarantee 1 broken: a non-finite vertex", detail);
    if (!c.watertight) finding("guarantee 2 broken: not watertight", detail);
    if (!c.oriented) finding("guarantee 2 broken: not consistently oriented", detail);
    if (!c.manifold) finding("guarantee 3 broken: not manifold", detail);
    if (!c.outward) finding("guarantee 4 broken: not outward", detail);
    if (sphere_topology) {
        if (c.genus != 0) finding("guarantee 5 broken: genus is not 0", detail);
        if (c.components != 1) finding("guarantee 5 broken: not one component", detail);
    }
    if (c.genus != report.genus || c.components != report.components)
        finding("the report's genus or component count differs from the mesh's", detail);
    if (report.faces != int64_t(mesh.quads.size()) || report.vertices != int64_t(mesh.vertices.size()))
        finding("the report's counts differ from the mesh", detail);
}

void check_self_intersections(const Mesh& mesh, bool across_threads) {
    SelfIntersectionOptions o;
    o.list_pairs = true;
    const SelfIntersections s = count_self_intersections(mesh, o);
    if (s.count != int64_t(s.pairs.size()) || !std::is_sorted(s.pairs.begin(), s.pairs.end()))
        finding("self-intersections: the pairs do not match their count or are out of order");
    for (const FacePair& p : s.pairs) {
        if (p[0] >= p[1]) finding("self-intersections: a pair out of order");
        for (int32_t u : mesh.quads[size_t(p[0])])
            for (int32_t v : mesh.quads[size_t(p[1])])
                if (u == v) finding("self-intersections: a pair shares a vertex");
    }
    if (across_threads) {
        o.threads = 3;
        if (count_self_intersections(mesh, o).pairs != s.pairs) finding("self-intersections differ across thread counts");
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    Bytes in(data, size);
    const uint8_t flags = in.u8();
    const bool float32 = flags & 1;
    const uint8_t shape = uint8_t(flags >> 1);  // layout bits
    const bool twice = (in.u8() % 4) == 0;
    const uint16_t cancel_at = in.u16();        // 0: never; else the k-th progress call cancels
    const bool cancel = (cancel_at & 0x8000) && cancel_at != 0x8000;
    const int64_t cancel_call = cancel_at & 0x7FFF;
    const Options options = fuzz_options(in);
    const std::vector<double> cloud = fuzz_cloud(in, float32);
    std::vector<unsigned char> storage;
    const PointsView view = layout(cloud, float32, shape, storage);

    static const bool verbose = std::getenv("SCANQUAD_FUZZ_VERBOSE") != nullptr;
    if (verbose)
        std::fprintf(stderr,
                     "recipe: points=%lld float32=%d row_stride=%lld col_stride=%lld twice=%d cancel=%lld\n"
                     "  target_faces=%lld leaf_size=%lld adaptive=%d regular=%d align_depth=%d threads=%d rectify=%d smooth=%d "
                     "subdiv=%d reduce=%d project=%d auto=%d bridges=%d untangle=%d repair=%d unfold=%d reconnect=%d phi=%g theta=%g "
                     "size=%g data=%g lambda=%g\n",
                     (long long)view.count, int(float32), (long long)view.row_stride, (long long)view.col_stride,
                     int(twice), cancel ? (long long)cancel_call : -1LL, (long long)options.target_faces,
                     (long long)options.leaf_size, int(options.adaptive), int(options.regular_reduction), options.align_depth, options.threads,
                     options.rectify_iterations, options.smooth_iterations, options.subdivision_levels,
                     int(options.reduce_singularities), int(options.project_subdivision), int(options.topology_auto),
                     int(options.fill_bridges), int(options.untangle), int(options.repair_corners),
                     int(options.unfold_pleats), int(options.reconnect_bad_quads),
                     options.fill_weight_phi, options.fill_weight_theta,
                     options.fill_weight_size, options.fill_weight_data, options.interconnect_lambda);

    int64_t calls = 0;
    ProgressFn progress = [&](const char* stage, double fraction) {
        if (stage == nullptr || !(fraction >= 0.0 && fraction <= 1.0)) finding("bad progress call");
        ++calls;
        return !(cancel && calls == cancel_call);
    };

    Mesh mesh;
    Report report;
    try {
        mesh = quad_mesh(view, options, progress, report);
    } catch (const InvalidInput& e) {
        if (verbose) std::fprintf(stderr, "InvalidInput: %s\n", e.what());
        if (std::string(e.what()).empty()) finding("an InvalidInput without a message");
        return 0;
    } catch (const Cancelled&) {
        if (!cancel) finding("Cancelled without a cancel");
        return 0;
    } catch (const std::exception& e) {
        finding("an exception other than InvalidInput/Cancelled:", e.what());
    } catch (...) {
        finding("a non-std exception");
    }
    if (verbose) {  // where a slow input spends its time
        std::fprintf(stderr, "faces=%lld seconds:", (long long)mesh.quads.size());
        for (const auto& [stage, seconds] : report.seconds) std::fprintf(stderr, " %s=%.3f", stage.c_str(), seconds);
        std::fprintf(stderr, "\n");
    }
    check_guarantees(mesh, report, !options.topology_auto && !options.fill_bridges);
    check_self_intersections(mesh, twice);
    if (twice) {  // guarantee 6, across thread counts too
        Mesh again;
        Report r2;
        Options other = options;
        other.threads = options.threads == 1 ? 3 : 1;
        try {
            again = quad_mesh(view, other, nullptr, r2);
        } catch (...) {
            finding("the second run threw where the first did not");
        }
        if (again.quads != mesh.quads || again.vertices.size() != mesh.vertices.size())
            finding("guarantee 6 broken: two runs gave different meshes");
        for (size_t i = 0; i < mesh.vertices.size(); ++i)
            if (std::memcmp(again.vertices[i].data(), mesh.vertices[i].data(), sizeof(Vec3)) != 0)
                finding("guarantee 6 broken: two runs gave different vertex positions");
    }
    return 0;
}
