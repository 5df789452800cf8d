#pragma once
// Shared inputs for the stage tests, all built in code and deterministic: point clouds sampled
// from simple surfaces, and small hand-made quad meshes.
#include "types.h"
#include <Eigen/Geometry>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

namespace scanquad::test {

//! A deterministic generator (std::mt19937_64 with an explicit, portable uniform mapping).
class Rng {
public:
    explicit Rng(uint64_t seed) : gen_(seed) {}
    double uniform() { return double(gen_() >> 11) * (1.0 / 9007199254740992.0); }  // [0, 1)
    double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
    double normal() {  // Box-Muller
        const double u1 = 1.0 - uniform(), u2 = uniform();
        return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
    }
    Vec3 on_unit_sphere() {
        for (;;) {
            const Vec3 p(normal(), normal(), normal());
            const double n = p.norm();
            if (n > 1e-9) return p / n;
        }
    }

private:
    std::mt19937_64 gen_;
};

//! #n points on the sphere of `radius` about `center`.
inline std::vector<Vec3> sphere(int64_t n, double radius = 1.0, const Vec3& center = Vec3::Zero(), uint64_t seed = 1) {
    Rng rng(seed);
    std::vector<Vec3> p(static_cast<size_t>(n));
    for (auto& q : p) q = center + radius * rng.on_unit_sphere();
    return p;
}

//! #n points on the axis-aligned ellipsoid with semi-axes `axes`.
inline std::vector<Vec3> ellipsoid(int64_t n, const Vec3& axes, uint64_t seed = 2) {
    Rng rng(seed);
    std::vector<Vec3> p(static_cast<size_t>(n));
    for (auto& q : p) q = rng.on_unit_sphere().cwiseProduct(axes);
    return p;
}

//! #n points on the surface of the cube [-h, h]^3 (sharp edges and corners).
inline std::vector<Vec3> cube_surface(int64_t n, double h = 1.0, uint64_t seed = 3) {
    Rng rng(seed);
    std::vector<Vec3> p(static_cast<size_t>(n));
    for (size_t i = 0; i < p.size(); ++i) {
        const int face = int(i % 6);
        const int axis = face / 2;
        Vec3 q(rng.uniform(-h, h), rng.uniform(-h, h), rng.uniform(-h, h));
        q[axis] = (face % 2) ? h : -h;
        p[i] = q;
    }
    return p;
}

//! #n points of the flat square [-1, 1]^2 x {0}.
inline std::vector<Vec3> flat_square(int64_t n, uint64_t seed = 4) {
    Rng rng(seed);
    std::vector<Vec3> p(static_cast<size_t>(n));
    for (auto& q : p) q = Vec3(rng.uniform(-1, 1), rng.uniform(-1, 1), 0.0);
    return p;
}

//! A unit sphere with `fraction` of its samples on the upper hemisphere.
inline std::vector<Vec3> lopsided_sphere(int64_t n, double fraction = 0.9, uint64_t seed = 5) {
    Rng rng(seed);
    std::vector<Vec3> p(static_cast<size_t>(n));
    for (size_t i = 0; i < p.size(); ++i) {
        Vec3 q = rng.on_unit_sphere();
        const bool upper = double(i) < fraction * double(n);
        if ((q.z() >= 0) != upper) q.z() = -q.z();
        p[i] = q;
    }
    return p;
}

//! #n points on the segment from `a` to `b`.
inline std::vector<Vec3> segment(int64_t n, const Vec3& a, const Vec3& b, uint64_t seed = 6) {
    Rng rng(seed);
    std::vector<Vec3> p(static_cast<size_t>(n));
    for (auto& q : p) q = a + rng.uniform() * (b - a);
    return p;
}

//! A copy of `p` with Gaussian noise of standard deviation `sigma` on every coordinate.
inline std::vector<Vec3> noisy(std::vector<Vec3> p, double sigma, uint64_t seed = 7) {
    Rng rng(seed);
    for (auto& q : p) q += sigma * Vec3(rng.normal(), rng.normal(), rng.normal());
    return p;
}

//! The points p turned by the rotation R (about the origin).
inline std::vector<Vec3> rotated(const std::vector<Vec3>& p, const Eigen::Matrix3d& R) {
    std::vector<Vec3> out(p.size());
    for (size_t i = 0; i < p.size(); ++i) out[i] = R * p[i];
    return out;
}

inline std::vector<Vec3f> to_float(const std::vector<Vec3>& p) {
    std::vector<Vec3f> out(p.size());
    for (size_t i = 0; i < p.size(); ++i) out[i] = p[i].cast<float>();
    return out;
}

//! A view of a packed #P by 3 float64 array.
inline PointsView view_of(const std::vector<Vec3>& p) {
    PointsView v;
    v.data = p.data();
    v.count = std::ptrdiff_t(p.size());
    v.row_stride = sizeof(Vec3);
    v.col_stride = sizeof(double);
    v.is_float32 = false;
    return v;
}

//! The unit cube [0, 1]^3: 8 vertices, 6 quads counter-clockwise seen from outside.
inline Mesh cube(const Vec3& offset = Vec3::Zero(), double size = 1.0) {
    Mesh m;
    for (int i = 0; i < 8; ++i) m.vertices.push_back(offset + size * Vec3(i & 1, (i >> 1) & 1, (i >> 2) & 1));
    m.quads = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
    return m;
}

//! The union of two meshes (b's indices shifted), optionally identifying b's vertex `bv` with
//! a's vertex `av`.
inline Mesh merged(const Mesh& a, const Mesh& b, int32_t av = -1, int32_t bv = -1) {
    Mesh m = a;
    std::vector<int32_t> map(b.vertices.size());
    for (size_t i = 0; i < b.vertices.size(); ++i) {
        if (int32_t(i) == bv) {
            map[i] = av;
            continue;
        }
        map[i] = int32_t(m.vertices.size());
        m.vertices.push_back(b.vertices[i]);
    }
    for (const Quad& q : b.quads) m.quads.push_back({map[size_t(q[0])], map[size_t(q[1])], map[size_t(q[2])], map[size_t(q[3])]});
    return m;
}

//! An n by m quad torus (radii R, r), consistently oriented: genus 1.
inline Mesh torus(int n = 6, int m = 4, double R = 2.0, double r = 0.5) {
    Mesh t;
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < m; ++j) {
            const double u = 2 * M_PI * i / n, v = 2 * M_PI * j / m;
            t.vertices.emplace_back((R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u), r * std::sin(v));
        }
    auto id = [&](int i, int j) { return int32_t(((i + n) % n) * m + (j + m) % m); };
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < m; ++j) t.quads.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)});
    return t;
}

//! An nx by ny grid of unit quads in the plane z = 0, counter-clockwise seen from +z (a disk).
inline Mesh grid(int nx, int ny) {
    Mesh g;
    for (int j = 0; j <= ny; ++j)
        for (int i = 0; i <= nx; ++i) g.vertices.emplace_back(i, j, 0.0);
    auto id = [&](int i, int j) { return int32_t(j * (nx + 1) + i); };
    for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) g.quads.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)});
    return g;
}

//! The surface of the cube [-1, 1]^3 with an n by n grid of quads on each side, welded: closed,
//! 6 n^2 quads counter-clockwise seen from outside. `spherical` moves the vertices onto the unit
//! sphere (a quad sphere).
inline Mesh cube_grid(int n, bool spherical = false) {
    Mesh m;
    std::vector<int32_t> id(size_t((n + 1) * (n + 1) * (n + 1)), -1);
    auto vertex = [&](int x, int y, int z) {
        int32_t& i = id[size_t((z * (n + 1) + y) * (n + 1) + x)];
        if (i < 0) {
            i = int32_t(m.vertices.size());
            const Vec3 p = Vec3(x, y, z) * (2.0 / n) - Vec3::Ones();
            m.vertices.push_back(spherical ? Vec3(p.normalized()) : p);
        }
        return i;
    };
    for (int a = 0; a < 3; ++a)
        for (int side : {0, n})
            for (int i = 0; i < n; ++i)
                for (int j = 0; j < n; ++j) {
                    Quad q;
                    const int di[4] = {0, 1, 1, 0}, dj[4] = {0, 0, 1, 1};
                    for (int k = 0; k < 4; ++k) {
                        int c[3];
                        c[a] = side, c[(a + 1) % 3] = i + di[k], c[(a + 2) % 3] = j + dj[k];
                        q[size_t(k)] = vertex(c[0], c[1], c[2]);
                    }
                    if (side == 0) std::swap(q[1], q[3]);  // e_(a+1) x e_(a+2) = e_a points inward there
                    m.quads.push_back(q);
                }
    return m;
}

}  // namespace scanquad::test
