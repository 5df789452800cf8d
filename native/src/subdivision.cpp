#include "subdivision.h"

#include <opensubdiv/far/error.h>
#include <opensubdiv/far/primvarRefiner.h>
#include <opensubdiv/far/topologyDescriptor.h>
#include <opensubdiv/far/topologyRefinerFactory.h>

#include <algorithm>
#include <cmath>
#include <memory>

namespace scanquad {
namespace {

namespace Far = OpenSubdiv::Far;
namespace Sdc = OpenSubdiv::Sdc;

// OpenSubdiv reports topology errors and warnings on stderr unless told otherwise; the core
// never prints, so both go nowhere (a failed refinement is seen by its null result).
void ignore_error(Far::ErrorType, const char*) {}
void ignore_warning(const char*) {}

struct Point {
    double x = 0, y = 0, z = 0;
    void Clear(void* = nullptr) { x = y = z = 0; }
    void AddWithWeight(const Point& p, float w) {
        x += double(w) * p.x;
        y += double(w) * p.y;
        z += double(w) * p.z;
    }
};

}  // namespace

bool subdivide_catmull_clark(const Mesh& base, int levels, Mesh& out) {
    if (levels <= 0) {
        out = base;
        return true;
    }
    Far::SetErrorCallback(ignore_error);
    Far::SetWarningCallback(ignore_warning);

    std::vector<int> verts_per_face(base.quads.size(), 4);
    std::vector<Far::Index> indices;
    indices.reserve(4 * base.quads.size());
    for (const Quad& q : base.quads)
        for (int32_t v : q) indices.push_back(Far::Index(v));
    Far::TopologyDescriptor desc;
    desc.numVertices = int(base.vertices.size());
    desc.numFaces = int(base.quads.size());
    desc.numVertsPerFace = verts_per_face.data();
    desc.vertIndicesPerFace = indices.data();

    Sdc::Options sdc;
    // The default boundary rule is NONE; set it explicitly (our meshes are closed, so it never acts).
    sdc.SetVtxBoundaryInterpolation(Sdc::Options::VTX_BOUNDARY_EDGE_ONLY);
    sdc.SetFVarLinearInterpolation(Sdc::Options::FVAR_LINEAR_ALL);
    sdc.SetCreasingMethod(Sdc::Options::CREASE_UNIFORM);
    sdc.SetTriangleSubdivision(Sdc::Options::TRI_SUB_CATMARK);
    using Factory = Far::TopologyRefinerFactory<Far::TopologyDescriptor>;
    std::unique_ptr<Far::TopologyRefiner> refiner(
        Factory::Create(desc, Factory::Options(Sdc::SCHEME_CATMARK, sdc)));
    if (!refiner) return false;
    Far::TopologyRefiner::UniformOptions uniform(levels);
    uniform.fullTopologyInLastLevel = false;
    refiner->RefineUniform(uniform);

    std::vector<Point> points(size_t(refiner->GetNumVerticesTotal()));
    for (size_t v = 0; v < base.vertices.size(); ++v)
        points[v] = {base.vertices[v].x(), base.vertices[v].y(), base.vertices[v].z()};
    Far::PrimvarRefiner primvar(*refiner);
    Point* src = points.data();
    for (int level = 1; level <= levels; ++level) {
        Point* dst = src + refiner->GetLevel(level - 1).GetNumVertices();
        primvar.Interpolate(level, src, dst);
        src = dst;
    }

    const Far::TopologyLevel& last = refiner->GetLevel(levels);
    Mesh result;
    result.vertices.resize(size_t(last.GetNumVertices()));
    for (size_t v = 0; v < result.vertices.size(); ++v) result.vertices[v] = Vec3(src[v].x, src[v].y, src[v].z);
    result.quads.resize(size_t(last.GetNumFaces()));
    for (int f = 0; f < last.GetNumFaces(); ++f) {
        const Far::ConstIndexArray fv = last.GetFaceVertices(f);
        if (fv.size() != 4) return false;
        for (int k = 0; k < 4; ++k) result.quads[size_t(f)][size_t(k)] = int32_t(fv[k]);
    }
    out = std::move(result);
    return true;
}

ProjectionStats project_onto_samples(Mesh& mesh, const SampleSurface& surface, double max_move, Progress* progress,
                                     bool own_sheet) {
    ProjectionStats stats;
    const size_t nv = mesh.vertices.size();
    std::vector<double> edge_sum(nv, 0.0);
    std::vector<int32_t> edge_count(nv, 0);
    for (const Quad& q : mesh.quads)
        for (int k = 0; k < 4; ++k) {
            const int32_t a = q[size_t(k)], b = q[size_t((k + 1) % 4)];
            const double l = (mesh.vertices[size_t(a)] - mesh.vertices[size_t(b)]).norm();
            edge_sum[size_t(a)] += l;
            edge_sum[size_t(b)] += l;
            edge_count[size_t(a)] += 2;  // each edge is seen from both of its faces
            edge_count[size_t(b)] += 2;
        }
    // Each vertex's outward side (its faces' normals summed): a thin part's sheets stay apart.
    std::vector<Vec3> side(nv, Vec3::Zero());
    for (const Quad& q : mesh.quads) {
        const Vec3 n = (mesh.vertices[size_t(q[2])] - mesh.vertices[size_t(q[0])])
                           .cross(mesh.vertices[size_t(q[3])] - mesh.vertices[size_t(q[1])]);
        for (int32_t v : q) side[size_t(v)] += n;
    }
    std::vector<Vec3> target = mesh.vertices;
    for (size_t v = 0; v < nv; ++v) {
        Vec3 p;
        if (!surface.project(mesh.vertices[v], p, nullptr, own_sheet ? &side[v] : nullptr) || !p.allFinite()) continue;
        const double limit = max_move * edge_sum[v] / double(std::max(1, edge_count[v]));
        Vec3 d = p - mesh.vertices[v];
        const double len = d.norm();
        if (len > limit && len > 0.0) d *= limit / len;
        target[v] = mesh.vertices[v] + d;
        ++stats.projected;
        if (progress && (v & 4095) == 0) progress->update(double(v) / double(nv));
    }
    // A move that would fold or pinch a face is tried again at half, then a quarter, an eighth of
    // its length (a vertex at a concave crease can still come closer to the samples).
    const std::vector<Vec3> wanted = target;
    for (int halving = 0; halving < 4; ++halving) {
        const std::vector<Vec3> before = mesh.vertices;
        stats.reverted = move_without_folding(mesh, target);
        if (stats.reverted == 0) break;
        const double step = std::ldexp(1.0, -(halving + 1));
        bool any = false;
        for (size_t v = 0; v < nv; ++v) {
            target[v] = mesh.vertices[v];
            if (mesh.vertices[v] == before[v] && wanted[v] != before[v]) {
                target[v] = before[v] + step * (wanted[v] - before[v]);
                any = true;
            }
        }
        if (!any) break;
    }
    return stats;
}

}  // namespace scanquad
