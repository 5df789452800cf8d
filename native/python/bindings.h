#pragma once
#include <pybind11/pybind11.h>

namespace scanquad::python {

void bind_pipeline(pybind11::module_& m);
void bind_check(pybind11::module_& m);
void bind_self_intersection(pybind11::module_& m);
void bind_optimisation(pybind11::module_& m);
void bind_io(pybind11::module_& m);

}  // namespace scanquad::python
