#include "bindings.h"

#include "../src/colors.h"

#include <cstring>
#include <string>

namespace py = pybind11;

namespace scanquad::python {
namespace {

ColorsView colors_view(const py::array& colors) {
    if (colors.ndim() != 2 || (colors.shape(1) != 3 && colors.shape(1) != 4))
        throw InvalidInput("colors must be an N by 3 (RGB) or N by 4 (RGBA) array");
    ColorsView view;
    if (py::isinstance<py::array_t<uint8_t>>(colors)) view.type = ColorType::UInt8;
    else if (py::isinstance<py::array_t<uint16_t>>(colors)) view.type = ColorType::UInt16;
    else if (py::isinstance<py::array_t<float>>(colors)) view.type = ColorType::Float32;
    else if (py::isinstance<py::array_t<double>>(colors)) view.type = ColorType::Float64;
    else throw InvalidInput("colors must be uint8 (0-255), uint16 (0-65535), float32 or float64 (0-1)");
    view.data = colors.data();
    view.count = colors.shape(0);
    view.row_stride = colors.strides(0);
    view.col_stride = colors.strides(1);
    view.channels = int(colors.shape(1));
    return view;
}

Mesh mesh_of(const py::array_t<double, py::array::c_style | py::array::forcecast>& vertices,
             const py::array_t<int32_t, py::array::c_style | py::array::forcecast>& quads) {
    if (vertices.ndim() != 2 || vertices.shape(1) != 3) throw InvalidInput("vertices must be an N by 3 array");
    if (quads.ndim() != 2 || quads.shape(1) != 4) throw InvalidInput("quads must be an F by 4 array");
    Mesh mesh;
    mesh.vertices.resize(size_t(vertices.shape(0)));
    const double* xyz = vertices.data();
    for (size_t i = 0; i < mesh.vertices.size(); ++i) mesh.vertices[i] = Vec3(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
    mesh.quads.resize(size_t(quads.shape(0)));
    if (!mesh.quads.empty()) std::memcpy(mesh.quads.data(), quads.data(), mesh.quads.size() * sizeof(Quad));
    for (const Quad& q : mesh.quads)
        for (int32_t v : q)
            if (v < 0 || size_t(v) >= mesh.vertices.size())
                throw InvalidInput("quads refer to vertex " + std::to_string(v) + ", but there are only " +
                                   std::to_string(mesh.vertices.size()) + " vertices");
    return mesh;
}

py::tuple transfer(const py::array& points, const py::array& colors,
                   const py::array_t<double, py::array::c_style | py::array::forcecast>& vertices,
                   const py::array_t<int32_t, py::array::c_style | py::array::forcecast>& quads, int neighbors, int threads) {
    const PointsView pv = points_view(points);
    const ColorsView cv = colors_view(colors);
    const Mesh mesh = mesh_of(vertices, quads);
    ColorTransferOptions options;
    options.neighbors = neighbors;
    options.threads = threads;
    ColorTransferStats stats;
    std::vector<float> out;
    {
        py::gil_scoped_release nogil;
        out = transfer_colors(pv, cv, mesh, options, stats);
    }
    py::array_t<float> result({py::ssize_t(mesh.vertices.size()), py::ssize_t(cv.channels)});
    if (!out.empty()) std::memcpy(result.mutable_data(), out.data(), out.size() * sizeof(float));
    py::dict d;
    d["channels"] = cv.channels;
    d["samples"] = stats.samples;
    d["from_samples"] = stats.from_samples;
    d["from_neighbors"] = stats.from_neighbors;
    d["thin_vertices"] = stats.thin_vertices;
    d["first_radius"] = stats.first_radius;
    d["reach"] = stats.reach;
    return py::make_tuple(result, d);
}

}  // namespace

void bind_colors(py::module_& m) {
    m.def("transfer_colors", &transfer, py::arg("points"), py::arg("colors"), py::arg("vertices"), py::arg("quads"),
          py::arg("neighbors") = 8, py::arg("threads") = 0,
          "transfer_colors(points: (N,3) float32|float64, colors: (N,3|4) uint8|uint16|float32|float64, vertices: (V,3), "
          "quads: (F,4), neighbors=8, threads=0) -> ((V,3|4) float32 in 0-1, stats dict)");
}

}  // namespace scanquad::python
