// Self-intersections of a polygon mesh: behind scanquad.check_mesh's `self_intersections` and
// scanquad.self_intersections.
#include "bindings.h"

#include "../src/exceptions.h"
#include "../src/self_intersection.h"

#include <pybind11/numpy.h>

namespace py = pybind11;

namespace scanquad::python {
namespace {

py::tuple self_intersections(const py::array_t<double, py::array::c_style | py::array::forcecast>& vertices,
                             const py::array_t<int32_t, py::array::c_style | py::array::forcecast>& corners,
                             const py::array_t<int64_t, py::array::c_style | py::array::forcecast>& offsets,
                             bool list_pairs, int threads) {
    if (vertices.ndim() != 2 || vertices.shape(1) != 3) throw InvalidInput("vertices must be an N by 3 array");
    if (corners.ndim() != 1) throw InvalidInput("corners must be a flat array of vertex indices");
    if (offsets.ndim() != 1 || offsets.shape(0) < 1) throw InvalidInput("offsets must be a flat array of #faces + 1 corner offsets");
    const int64_t faces = offsets.shape(0) - 1;
    if (offsets.at(faces) != corners.shape(0)) throw InvalidInput("the last offset must be the number of corners");
    SelfIntersections found;
    {
        py::gil_scoped_release nogil;
        const FaceIntersectionIndex index(reinterpret_cast<const Vec3*>(vertices.data()), vertices.shape(0),
                                          corners.data(), offsets.data(), faces);
        SelfIntersectionOptions options;
        options.list_pairs = list_pairs;
        options.threads = threads;
        found = count_self_intersections(index, options);
    }
    if (!list_pairs) return py::make_tuple(found.count, py::none());
    py::array_t<int32_t> pairs({py::ssize_t(found.pairs.size()), py::ssize_t(2)});
    auto out = pairs.mutable_unchecked<2>();
    for (size_t i = 0; i < found.pairs.size(); ++i) out(py::ssize_t(i), 0) = found.pairs[i][0], out(py::ssize_t(i), 1) = found.pairs[i][1];
    return py::make_tuple(found.count, pairs);
}

}  // namespace

void bind_self_intersection(py::module_& m) {
    m.def("self_intersections", &self_intersections, py::arg("vertices"), py::arg("corners"), py::arg("offsets"),
          py::arg("list_pairs") = false, py::arg("threads") = 1,
          "self_intersections(vertices: (V,3) float64, corners: (C,) int32, offsets: (F+1,) int64, list_pairs, "
          "threads) -> (count, (K,2) int32 pairs or None)");
}

}  // namespace scanquad::python
