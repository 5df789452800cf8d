// The measures of the mesh optimisation (issue 4): what the benchmark and the tests report.
#include "bindings.h"

#include "../src/exceptions.h"
#include "../src/singularity.h"
#include "../src/smoothing.h"
#include "../src/untangle.h"

#include <pybind11/numpy.h>

#include <algorithm>

namespace py = pybind11;

namespace scanquad::python {
namespace {

py::dict quality(const py::array_t<double, py::array::c_style | py::array::forcecast>& points,
                 const py::array_t<double, py::array::c_style | py::array::forcecast>& vertices,
                 const py::array_t<int32_t, py::array::c_style | py::array::forcecast>& quads, bool folds) {
    if (points.ndim() != 2 || points.shape(1) != 3) throw InvalidInput("points must be an N by 3 array");
    if (vertices.ndim() != 2 || vertices.shape(1) != 3) throw InvalidInput("vertices must be an N by 3 array");
    if (quads.ndim() != 2 || quads.shape(1) != 4) throw InvalidInput("quads must be an F by 4 array");
    Mesh mesh;
    const auto* v = reinterpret_cast<const Vec3*>(vertices.data());
    mesh.vertices.assign(v, v + vertices.shape(0));
    const auto* q = reinterpret_cast<const Quad*>(quads.data());
    mesh.quads.assign(q, q + quads.shape(0));
    for (const Quad& f : mesh.quads)
        for (int32_t i : f)
            if (i < 0 || i >= int32_t(mesh.vertices.size())) throw InvalidInput("quads refer to a vertex that does not exist");
    std::vector<Vec3f> samples(size_t(points.shape(0)));
    const double* p = points.data();
    for (size_t i = 0; i < samples.size(); ++i) samples[i] = Vec3f(float(p[3 * i]), float(p[3 * i + 1]), float(p[3 * i + 2]));
    SurfaceDistance dist;
    int64_t bad = 0, reflex = 0, deviation = 0, folded = 0, bad_at_fold = 0;
    double worst = 1.0;
    {
        py::gil_scoped_release nogil;
        dist = surface_distance(samples, mesh);
        for (const Quad& f : mesh.quads) {
            const double s = min_corner_sine(mesh.vertices, f);
            worst = std::min(worst, s);
            bad += s < kBadCornerSine;
            reflex += s <= 0.0;
        }
        deviation = valence_deviation(mesh);
        if (folds && !samples.empty() && !mesh.quads.empty()) {
            // Judged as the untangling judges them: against the samples' own orientation.
            const SampleSurface surface(samples);
            const OrientedSamples oriented = oriented_samples(surface);
            const std::vector<uint8_t> f =
                folded_faces(mesh, reference_normals(mesh, oriented.points, oriented.normals));
            std::vector<uint8_t> at_fold(mesh.vertices.size(), 0);
            for (size_t i = 0; i < f.size(); ++i)
                if (f[i]) {
                    ++folded;
                    for (int32_t u : mesh.quads[i]) at_fold[size_t(u)] = 1;
                }
            for (const Quad& q : mesh.quads)
                if (min_corner_sine(mesh.vertices, q) < kBadCornerSine)
                    bad_at_fold += std::any_of(q.begin(), q.end(), [&](int32_t u) { return at_fold[size_t(u)] != 0; });
        }
    }
    const double nf = double(std::max<size_t>(1, mesh.quads.size()));
    py::dict d;
    d["bad_corner_share"] = double(bad) / nf;
    d["reflex_share"] = double(reflex) / nf;
    d["worst_corner_sine"] = worst;
    d["valence_deviation"] = deviation;
    d["mean_distance"] = dist.mean;
    d["max_distance"] = dist.max;
    if (folds) {
        d["folded_share"] = double(folded) / nf;
        d["bad_at_fold_share"] = double(bad_at_fold) / nf;
    }
    return d;
}

}  // namespace

void bind_optimisation(py::module_& m) {
    m.def("mesh_quality", &quality, py::arg("points"), py::arg("vertices"), py::arg("quads"),
          py::arg("folds") = false,
          "mesh_quality(points: (P,3), vertices: (V,3), quads: (F,4), folds: bool = False) -> dict");
}

}  // namespace scanquad::python
