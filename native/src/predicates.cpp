#include "predicates.h"

#include <cmath>

// The filter's bounds assume every operation is rounded once: this file is compiled with
// -ffp-contract=off (CMakeLists.txt), so that no multiply-add is fused behind its back.

namespace scanquad {
namespace {

constexpr double kEpsilon = 0x1p-53;  // half an ulp of 1
constexpr double kOrient2dBound = (3.0 + 16.0 * kEpsilon) * kEpsilon;
constexpr double kOrient3dBound = (7.0 + 56.0 * kEpsilon) * kEpsilon;

//! A nonoverlapping expansion: the exact sum of its components (Shewchuk's section 2). 192
//! components hold orient3d's determinant of exact coordinate differences (2 x 2 x 2 x 16 x 3).
struct Expansion {
    double c[192];
    int n = 0;
};

// x + y = s + e exactly (Knuth's two-sum).
inline void two_sum(double x, double y, double& s, double& e) {
    s = x + y;
    const double bv = s - x, av = s - bv;
    e = (x - av) + (y - bv);
}

// e + b, nonoverlapping, zero components dropped (Shewchuk's Grow-Expansion).
Expansion grow(const Expansion& e, double b) {
    Expansion h;
    double q = b;
    for (int i = 0; i < e.n; ++i) {
        double err;
        two_sum(q, e.c[i], q, err);
        if (err != 0.0) h.c[h.n++] = err;
    }
    if (q != 0.0 || h.n == 0) h.c[h.n++] = q;
    return h;
}

Expansion sum(const Expansion& e, const Expansion& f) {
    Expansion h = e;
    for (int i = 0; i < f.n; ++i) h = grow(h, f.c[i]);
    return h;
}

Expansion negated(Expansion e) {
    for (int i = 0; i < e.n; ++i) e.c[i] = -e.c[i];
    return e;
}

Expansion product(const Expansion& e, const Expansion& f) {
    Expansion h;
    for (int i = 0; i < e.n; ++i)
        for (int j = 0; j < f.n; ++j) {
            const double p = e.c[i] * f.c[j];
            h = grow(grow(h, std::fma(e.c[i], f.c[j], -p)), p);  // p + its rounding error, exactly
        }
    return h;
}

Expansion difference(double x, double y) {  // x - y exactly, two components
    Expansion h;
    double s, e;
    two_sum(x, -y, s, e);
    h.c[h.n++] = e;
    h.c[h.n++] = s;
    return h;
}

// The sign of a nonoverlapping expansion is the sign of its largest component.
int sign(const Expansion& e) {
    double largest = 0.0;
    for (int i = 0; i < e.n; ++i)
        if (std::abs(e.c[i]) > std::abs(largest)) largest = e.c[i];
    return (largest > 0.0) - (largest < 0.0);
}

int orient2d_exact(const Vec3& a, const Vec3& b, const Vec3& c, int u, int v) {
    const Expansion left = product(difference(b[u], a[u]), difference(c[v], a[v]));
    const Expansion right = product(difference(b[v], a[v]), difference(c[u], a[u]));
    return sign(sum(left, negated(right)));
}

int orient3d_exact(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
    Expansion u[3], v[3], w[3];
    for (int k = 0; k < 3; ++k) {
        u[k] = difference(b[k], a[k]);
        v[k] = difference(c[k], a[k]);
        w[k] = difference(d[k], a[k]);
    }
    auto minor = [](const Expansion& p, const Expansion& q, const Expansion& r, const Expansion& s) {
        return sum(product(p, q), negated(product(r, s)));  // p q - r s
    };
    const Expansion det = sum(sum(product(u[2], minor(v[0], w[1], w[0], v[1])),
                                  product(v[2], minor(w[0], u[1], u[0], w[1]))),
                              product(w[2], minor(u[0], v[1], v[0], u[1])));
    return sign(det);
}

}  // namespace

int orient2d(const Vec3& a, const Vec3& b, const Vec3& c, int u, int v) {
    const double left = (b[u] - a[u]) * (c[v] - a[v]);
    const double right = (b[v] - a[v]) * (c[u] - a[u]);
    const double det = left - right;
    const double bound = kOrient2dBound * (std::abs(left) + std::abs(right));
    if (det > bound) return 1;
    if (-det > bound) return -1;
    return orient2d_exact(a, b, c, u, v);
}

int orient3d(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
    const double ux = b.x() - a.x(), uy = b.y() - a.y(), uz = b.z() - a.z();
    const double vx = c.x() - a.x(), vy = c.y() - a.y(), vz = c.z() - a.z();
    const double wx = d.x() - a.x(), wy = d.y() - a.y(), wz = d.z() - a.z();
    const double vxwy = vx * wy, wxvy = wx * vy;
    const double wxuy = wx * uy, uxwy = ux * wy;
    const double uxvy = ux * vy, vxuy = vx * uy;
    const double det = uz * (vxwy - wxvy) + vz * (wxuy - uxwy) + wz * (uxvy - vxuy);
    const double permanent = (std::abs(vxwy) + std::abs(wxvy)) * std::abs(uz) +
                             (std::abs(wxuy) + std::abs(uxwy)) * std::abs(vz) +
                             (std::abs(uxvy) + std::abs(vxuy)) * std::abs(wz);
    const double bound = kOrient3dBound * permanent;
    if (det > bound) return 1;
    if (-det > bound) return -1;
    return orient3d_exact(a, b, c, d);
}

}  // namespace scanquad
