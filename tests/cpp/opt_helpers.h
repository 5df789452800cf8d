#pragma once
// Helpers shared by the optimisation tests (smoothing, singularity, subdivision, untangling).
#include "clouds.h"
#include "expect_mesh.h"
#include "mesh_check.h"
#include "pipeline.h"
#include "smoothing.h"
#include "subdivision.h"

#include <gtest/gtest.h>

#include <cmath>

namespace scanquad::test {

inline Mesh run_pipeline(const std::vector<Vec3>& cloud, const Options& o, Report* report = nullptr) {
    Report r;
    Mesh m = quad_mesh(view_of(cloud), o, ProgressFn(), r);
    if (report) *report = r;
    return m;
}

//! A cube [0,1]^3 refined into an n by n grid per side, vertices on the cube's surface.
inline Mesh grid_cube(int levels) {
    Mesh m;
    EXPECT_TRUE(subdivide_catmull_clark(cube(), levels, m));
    for (Vec3& p : m.vertices) {
        const Vec3 c = p - Vec3::Constant(0.5);
        p = Vec3::Constant(0.5) + c * (0.5 / c.cwiseAbs().maxCoeff());
    }
    return m;
}

//! A cube of 8 by 8 quads per side whose top side has a 3 by 3 block of vertices mirrored across
//! the block's middle line x = 0.5: the faces inside the block turn over (face the inside of the
//! cube), the ring around it is pinched; the mesh stays closed and consistently oriented.
inline Mesh folded_cube() {
    Mesh m = grid_cube(3);
    for (Vec3& p : m.vertices)
        if (std::abs(p.z() - 1.0) < 1e-9 && std::abs(p.x() - 0.5) < 0.2 && std::abs(p.y() - 0.5) < 0.2)
            p.x() = 1.0 - p.x();
    return m;
}

//! #n samples on the surface of the cube [0,1]^3.
inline std::vector<Vec3f> cube_samples(int64_t n) {
    std::vector<Vec3> p = cube_surface(n, 0.5);
    for (Vec3& q : p) q += Vec3::Constant(0.5);
    return to_float(p);
}

//! Quads whose worst corner's sine is below `floor` (by default: reflex or near-degenerate).
inline int64_t bad_quads(const Mesh& m, double floor = kBadCornerSine) {
    int64_t n = 0;
    for (const Quad& q : m.quads) n += min_corner_sine(m.vertices, q) < floor;
    return n;
}

inline std::vector<int> valences(const Mesh& m) {
    std::vector<int> v(m.vertices.size(), 0);
    for (const Quad& q : m.quads)
        for (int32_t i : q) ++v[size_t(i)];
    return v;
}

}  // namespace scanquad::test
