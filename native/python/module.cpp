// scanquad._native: the compiled core. The package's api.py validates arguments and re-exports.
#include "bindings.h"

#include "../src/exceptions.h"

PYBIND11_MODULE(_native, m) {
    m.doc() = "ScanQuad's compiled core; use the scanquad package's functions instead.";
    pybind11::register_exception<scanquad::Cancelled>(m, "Cancelled");
    pybind11::register_exception<scanquad::InvalidInput>(m, "InvalidInput", PyExc_ValueError);
    scanquad::python::bind_pipeline(m);
    scanquad::python::bind_check(m);
    scanquad::python::bind_self_intersection(m);
    scanquad::python::bind_optimisation(m);
    scanquad::python::bind_io(m);
}
