#include "bindings.h"

#include "../src/exceptions.h"
#include "../src/pipeline.h"

#include <pybind11/numpy.h>

#include <memory>
#include <new>
#include <string>

namespace py = pybind11;

namespace scanquad::python {
namespace {

// Hands a std::vector's buffer to numpy without copying.
template <typename Elem, typename Scalar, size_t Cols>
py::array take_rows(std::vector<Elem>&& rows) {
    auto* owner = new std::vector<Elem>(std::move(rows));
    py::capsule free_when_done(owner, [](void* p) { delete static_cast<std::vector<Elem>*>(p); });
    static_assert(sizeof(Elem) == Cols * sizeof(Scalar), "rows must be packed");
    return py::array_t<Scalar>({py::ssize_t(owner->size()), py::ssize_t(Cols)},
                               {py::ssize_t(sizeof(Elem)), py::ssize_t(sizeof(Scalar))},
                               reinterpret_cast<const Scalar*>(owner->data()), free_when_done);
}

PointsView view_of(const py::array& points) {
    if (points.ndim() != 2 || points.shape(1) != 3)
        throw InvalidInput("points must be an N by 3 array");
    PointsView view;
    if (py::isinstance<py::array_t<float>>(points))
        view.is_float32 = true;
    else if (!py::isinstance<py::array_t<double>>(points))
        throw InvalidInput("points must be float32 or float64");
    view.data = points.data();
    view.count = points.shape(0);
    view.row_stride = points.strides(0);
    view.col_stride = points.strides(1);
    return view;
}

Options options_of(const py::dict& d) {
    Options o;
    auto get = [&](const char* key, auto& field) {
        if (d.contains(key)) field = d[key].cast<std::decay_t<decltype(field)>>();
    };
    get("target_faces", o.target_faces);
    get("leaf_size", o.leaf_size);
    get("rectify_iterations", o.rectify_iterations);
    get("smooth_iterations", o.smooth_iterations);
    get("subdivision_levels", o.subdivision_levels);
    get("fill_weight_phi", o.fill_weight_phi);
    get("fill_weight_theta", o.fill_weight_theta);
    get("fill_weight_size", o.fill_weight_size);
    get("interconnect_lambda", o.interconnect_lambda);
    get("align_depth", o.align_depth);
    get("threads", o.threads);
    get("reduce_singularities", o.reduce_singularities);
    get("project_subdivision", o.project_subdivision);
    get("untangle", o.untangle);
    get("repair_corners", o.repair_corners);
    get("unfold_pleats", o.unfold_pleats);
    get("reconnect_bad_quads", o.reconnect_bad_quads);
    get("fill_weight_data", o.fill_weight_data);
    get("surface_adjacency", o.surface_adjacency);
    if (d.contains("topology")) {
        const auto topology = d["topology"].cast<std::string>();
        if (topology != "sphere" && topology != "auto") throw InvalidInput("topology must be 'sphere' or 'auto'");
        o.topology_auto = topology == "auto";
    }
    if (d.contains("align")) {
        const auto align = d["align"].cast<std::string>();
        if (align != "axis" && align != "adaptive" && align != "adaptive_regular")
            throw InvalidInput("align must be 'axis', 'adaptive' or 'adaptive_regular'");
        o.adaptive = align != "axis";
        o.regular_reduction = align == "adaptive_regular";
    }
    return o;
}

py::dict report_of(const Report& r) {
    py::dict d;
    d["points"] = r.points;
    d["points_dropped"] = r.points_dropped;
    d["leaves"] = r.leaves;
    d["tiles"] = r.tiles;
    d["vertices"] = r.vertices;
    d["faces"] = r.faces;
    py::dict seconds;
    for (const auto& [stage, s] : r.seconds) seconds[py::str(stage)] = s;
    d["seconds"] = seconds;
    py::dict fallbacks;
    fallbacks["leaf_plane_fits"] = r.leaf_plane_fallbacks;
    fallbacks["leaf_clipped"] = r.leaf_clipped;
    fallbacks["interconnect_relaxed"] = r.interconnect_relaxed;
    fallbacks["fillup_relaxed"] = r.fillup_relaxed;
    fallbacks["fillup_split_vertices"] = r.fillup_split_vertices;
    fallbacks["fillup_off_surface"] = r.fillup_off_surface;
    d["fallbacks"] = fallbacks;
    py::dict optimisation;
    optimisation["singularity_rotations"] = r.singularity_rotations;
    optimisation["singularity_vertex_rotations"] = r.singularity_vertex_rotations;
    optimisation["singularity_collapses"] = r.singularity_collapses;
    optimisation["singularity_doublets"] = r.singularity_doublets;
    optimisation["singularity_unfolded"] = r.singularity_unfolded;
    optimisation["untangled_regions"] = r.untangled_regions;
    optimisation["folded_faces"] = r.folded_faces;
    optimisation["unfolded_regions"] = r.unfolded_regions;
    optimisation["reconnected_edges"] = r.reconnected_edges;
    optimisation["corners_bad_before"] = r.corners_bad_before;
    optimisation["corners_bad_after"] = r.corners_bad_after;
    optimisation["smoothing_reverted"] = r.smoothing_reverted;
    optimisation["subdivision_reverted"] = r.subdivision_reverted;
    d["optimisation"] = optimisation;
    d["flipped_outward"] = r.flipped_outward;
    d["tiles_reversed"] = r.tiles_reversed;
    d["genus"] = r.genus;
    d["genus_estimate"] = r.genus_estimate;
    d["components"] = r.components;
    d["pieces_dropped"] = r.pieces_dropped;
    d["debris_points"] = r.debris_points;
    py::dict bridges;
    bridges["split"] = r.bridges_split;
    bridges["merged"] = r.bridges_merged;
    bridges["pieces_joined"] = r.fillup_pieces_joined;
    d["interconnect_pieces"] = r.interconnect_pieces;
    d["bridges"] = bridges;
    d["fillup_unsupported"] = r.fillup_unsupported;
    py::list warnings;
    for (const auto& w : r.warnings) warnings.append(w);
    d["warnings"] = warnings;
    return d;
}

// Calls the Python progress callable under the GIL; an exception it raises stops the run and is
// re-raised to the caller unchanged.
struct CallbackBridge {
    PyObject* callable = nullptr;
    py::object error_type, error_value, error_trace;

    bool operator()(const char* stage, double fraction) {
        py::gil_scoped_acquire gil;
        try {
            py::object result = py::reinterpret_borrow<py::object>(callable)(stage, fraction);
            if (result.is_none()) return true;
            const int truth = PyObject_IsTrue(result.ptr());
            if (truth < 0) throw py::error_already_set();
            return truth != 0;
        } catch (py::error_already_set& e) {
            e.restore();
            PyObject *t, *v, *tb;
            PyErr_Fetch(&t, &v, &tb);
            error_type = py::reinterpret_steal<py::object>(t);
            error_value = py::reinterpret_steal<py::object>(v);
            error_trace = py::reinterpret_steal<py::object>(tb);
            return false;
        }
    }
};

py::tuple run(const py::array& points, const py::dict& options, const py::object& progress) {
    const PointsView view = view_of(points);
    const Options opts = options_of(options);
    CallbackBridge bridge;
    ProgressFn fn;
    if (!progress.is_none()) {
        bridge.callable = progress.ptr();
        fn = [&bridge](const char* stage, double fraction) { return bridge(stage, fraction); };
    }
    Report report;
    Mesh mesh;
    try {
        py::gil_scoped_release nogil;
        mesh = quad_mesh(view, opts, fn, report);
    } catch (const Cancelled&) {
        if (bridge.error_type) {
            PyErr_Restore(bridge.error_type.release().ptr(), bridge.error_value.release().ptr(),
                          bridge.error_trace.release().ptr());
            throw py::error_already_set();
        }
        throw;
    } catch (const std::bad_alloc&) {  // a clear MemoryError instead of "std::bad_alloc"
        PyErr_SetString(PyExc_MemoryError,
                        ("not enough memory to mesh " + std::to_string(view.count) +
                         " points; use fewer points (subsample the cloud) or a machine with more memory").c_str());
        throw py::error_already_set();
    }
    return py::make_tuple(take_rows<Vec3, double, 3>(std::move(mesh.vertices)),
                          take_rows<Quad, int32_t, 4>(std::move(mesh.quads)), report_of(report));
}

}  // namespace

void bind_pipeline(py::module_& m) {
    m.def("quad_mesh", &run, py::arg("points"), py::arg("options"), py::arg("progress") = py::none(),
          "quad_mesh(points: (N,3) float32|float64, options: dict, progress) -> (vertices, quads, report)");
}

}  // namespace scanquad::python
