#pragma once
#include "../src/exceptions.h"
#include "../src/types.h"

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

namespace scanquad::python {

void bind_pipeline(pybind11::module_& m);
void bind_check(pybind11::module_& m);
void bind_self_intersection(pybind11::module_& m);
void bind_optimisation(pybind11::module_& m);
void bind_io(pybind11::module_& m);
void bind_density(pybind11::module_& m);
void bind_colors(pybind11::module_& m);

//! A view of a #P by 3 float32 or float64 numpy array, any strides (no copy).
inline PointsView points_view(const pybind11::array& points) {
    if (points.ndim() != 2 || points.shape(1) != 3)
        throw InvalidInput("points must be an N by 3 array");
    PointsView view;
    if (pybind11::isinstance<pybind11::array_t<float>>(points))
        view.is_float32 = true;
    else if (!pybind11::isinstance<pybind11::array_t<double>>(points))
        throw InvalidInput("points must be float32 or float64");
    view.data = points.data();
    view.count = points.shape(0);
    view.row_stride = points.strides(0);
    view.col_stride = points.strides(1);
    return view;
}

}  // namespace scanquad::python
