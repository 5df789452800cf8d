#pragma once
// The benchmark programs' input: a bumpy ellipsoid with 0.1% noise, a closed scanned-like surface.
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

namespace scanquad::bench {

//! #n by 3 float64 points (row-major), deterministic.
inline std::vector<double> make_cloud(int64_t n) {
    std::mt19937_64 rng(12345);
    std::normal_distribution<double> gauss(0.0, 1.0);
    std::vector<double> xyz(size_t(3 * n));
    for (int64_t i = 0; i < n; ++i) {
        double x = gauss(rng), y = gauss(rng), z = gauss(rng);
        const double len = std::sqrt(x * x + y * y + z * z) + 1e-300;
        x /= len, y /= len, z /= len;
        const double bump = 1.0 + 0.15 * std::sin(5 * x) * std::sin(4 * y) * std::sin(3 * z);
        xyz[size_t(3 * i)] = 1.6 * x * bump + 0.003 * gauss(rng);
        xyz[size_t(3 * i + 1)] = 1.0 * y * bump + 0.003 * gauss(rng);
        xyz[size_t(3 * i + 2)] = 0.8 * z * bump + 0.003 * gauss(rng);
    }
    return xyz;
}

}  // namespace scanquad::bench
