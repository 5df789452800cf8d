// The surface of a cloud as the components stage measures it: the mesh density of an edge length.
#include "bindings.h"

#include "../src/components.h"
#include "../src/exceptions.h"
#include "../src/input.h"

#include <pybind11/numpy.h>

namespace py = pybind11;

namespace scanquad::python {
namespace {

py::dict surface_area(const py::array_t<double, py::array::c_style | py::array::forcecast>& points) {
    if (points.ndim() != 2 || points.shape(1) != 3) throw InvalidInput("points must be an N by 3 array");
    PointsView view;
    view.data = points.data();
    view.count = points.shape(0);
    view.row_stride = 3 * sizeof(double);
    view.col_stride = sizeof(double);
    Components found;
    double scale = 1.0;
    {
        py::gil_scoped_release nogil;
        const LocalPoints local = prepare_points(view);
        found = find_components(local.points);
        scale = local.scale;
    }
    py::list pieces;
    double total = 0.0;
    for (double a : found.area) {
        pieces.append(a * scale * scale);
        total += a * scale * scale;
    }
    py::dict d;
    d["area"] = total;
    d["pieces"] = pieces;
    d["spacing"] = found.spacing * scale;
    d["debris_points"] = found.dropped_points;
    return d;
}

}  // namespace

void bind_density(py::module_& m) {
    m.def("surface_area", &surface_area, py::arg("points"),
          "surface_area(points: (N,3) float64) -> dict: area (of the pieces topology 'auto' keeps, "
          "from their occupied cells), pieces (each one's area), spacing (the median spacing), "
          "debris_points; in the points' units");
}

}  // namespace scanquad::python
