// Colours onto the mesh (colors.h): the weighted mean of the nearest samples on the vertex's own
// side, never across a thin part; non-finite rows skipped; the same for every thread count.
#include "colors.h"

#include "clouds.h"
#include "exceptions.h"
#include "expect_mesh.h"
#include "pipeline.h"

#include <gtest/gtest.h>

#include <map>
#include <tuple>

using namespace scanquad;
using namespace scanquad::test;

namespace {

// The closed box [lo, hi] made of a lattice of n[0] x n[1] x n[2] cells: quads on its six faces,
// counter-clockwise seen from outside.
Mesh box_mesh(const Vec3& lo, const Vec3& hi, const int n[3]) {
    Mesh m;
    std::map<std::tuple<int, int, int>, int32_t> id;
    auto vertex = [&](int i, int j, int k) {
        const auto key = std::make_tuple(i, j, k);
        auto it = id.find(key);
        if (it != id.end()) return it->second;
        const Vec3 t(double(i) / n[0], double(j) / n[1], double(k) / n[2]);
        m.vertices.push_back(lo + t.cwiseProduct(hi - lo));
        return id[key] = int32_t(m.vertices.size() - 1);
    };
    for (int a = 0; a < 3; ++a)
        for (int side = 0; side < 2; ++side) {
            const int b = (a + 1) % 3, c = (a + 2) % 3;
            for (int i = 0; i < n[b]; ++i)
                for (int j = 0; j < n[c]; ++j) {
                    Quad q;
                    const int corner[4][2] = {{i, j}, {i + 1, j}, {i + 1, j + 1}, {i, j + 1}};
                    for (int k = 0; k < 4; ++k) {
                        int at[3];
                        at[a] = side ? n[a] : 0;
                        at[b] = corner[k][0];
                        at[c] = corner[k][1];
                        q[size_t(k)] = vertex(at[0], at[1], at[2]);
                    }
                    if (!side) std::swap(q[1], q[3]);  // e_b x e_c = e_a: reversed on the low side
                    m.quads.push_back(q);
                }
        }
    return m;
}

// #n samples on the box's surface, uniform by area.
std::vector<Vec3> box_samples(const Vec3& lo, const Vec3& hi, int64_t n, uint64_t seed = 11) {
    Rng rng(seed);
    const Vec3 s = hi - lo;
    const double areas[3] = {s.y() * s.z(), s.z() * s.x(), s.x() * s.y()};
    const double total = 2.0 * (areas[0] + areas[1] + areas[2]);
    std::vector<Vec3> p(static_cast<size_t>(n));
    for (auto& q : p) {
        double pick = rng.uniform() * total;
        int a = 0;
        while (a < 2 && pick >= 2.0 * areas[a]) pick -= 2.0 * areas[a++];
        q = Vec3(rng.uniform(lo.x(), hi.x()), rng.uniform(lo.y(), hi.y()), rng.uniform(lo.z(), hi.z()));
        q[a] = pick < areas[a] ? lo[a] : hi[a];
    }
    return p;
}

ColorsView view_of_colors(const std::vector<uint8_t>& rgb, int channels = 3) {
    ColorsView v;
    v.data = rgb.data();
    v.count = std::ptrdiff_t(rgb.size() / size_t(channels));
    v.row_stride = channels;
    v.col_stride = 1;
    v.channels = channels;
    v.type = ColorType::UInt8;
    return v;
}

ColorsView view_of_colors(const std::vector<double>& rgb, int channels = 3) {
    ColorsView v;
    v.data = rgb.data();
    v.count = std::ptrdiff_t(rgb.size() / size_t(channels));
    v.row_stride = std::ptrdiff_t(channels * sizeof(double));
    v.col_stride = sizeof(double);
    v.channels = channels;
    v.type = ColorType::Float64;
    return v;
}

}  // namespace

TEST(ColorTransfer, ThinPlateKeepsEachSidesColour) {
    // A plate 0.04 thick under a 20 x 20 lattice (edges 0.1): its top samples red, its bottom
    // ones blue. At this density the 8 nearest samples of a vertex reach 0.07 away, so nearest
    // samples alone would mix about 40% of the other side into every vertex.
    const Vec3 lo(-1, -1, -0.02), hi(1, 1, 0.02);
    const int n[3] = {20, 20, 1};
    const Mesh plate = box_mesh(lo, hi, n);
    expect_closed(plate);
    const std::vector<Vec3> p = box_samples(lo, hi, 4000);
    std::vector<uint8_t> rgb(3 * p.size(), 0);
    for (size_t i = 0; i < p.size(); ++i) {
        if (p[i].z() > 0.019) rgb[3 * i] = 255;          // top: red
        else if (p[i].z() < -0.019) rgb[3 * i + 2] = 255;  // bottom: blue
        else rgb[3 * i + 1] = 255;                         // rim: green
    }
    ColorTransferStats stats;
    const std::vector<float> c = transfer_colors(view_of(p), view_of_colors(rgb), plate, ColorTransferOptions(), stats);
    ASSERT_EQ(c.size(), 3 * plate.vertices.size());
    EXPECT_EQ(stats.samples, int64_t(p.size()));
    EXPECT_EQ(stats.from_neighbors, 0);
    int checked = 0;
    for (size_t v = 0; v < plate.vertices.size(); ++v) {
        const Vec3& q = plate.vertices[v];
        if (std::abs(q.x()) > 0.85 || std::abs(q.y()) > 0.85) continue;  // away from the rim
        const bool top = q.z() > 0;
        EXPECT_NEAR(c[3 * v + (top ? 0 : 2)], 1.0f, 1e-6) << "vertex " << v << " at " << q.transpose();
        EXPECT_EQ(c[3 * v + (top ? 2 : 0)], 0.0f) << "vertex " << v << " at " << q.transpose();
        ++checked;
    }
    EXPECT_GT(checked, 500);
    EXPECT_GT(stats.thin_vertices, checked);
}

TEST(ColorTransfer, FacingSheetsAcrossANarrowGapStayApart) {
    // Two plates 0.03 apart, each 0.2 thick: the faces across the gap are red (lower plate) and
    // blue (upper plate); neither takes the other's colour.
    const int n[3] = {16, 16, 2};
    const Mesh a = box_mesh(Vec3(-1, -1, -0.215), Vec3(1, 1, -0.015), n);
    const Mesh b = box_mesh(Vec3(-1, -1, 0.015), Vec3(1, 1, 0.215), n);
    const Mesh both = merged(a, b);
    std::vector<Vec3> p = box_samples(Vec3(-1, -1, -0.215), Vec3(1, 1, -0.015), 30000, 1);
    const std::vector<Vec3> upper = box_samples(Vec3(-1, -1, 0.015), Vec3(1, 1, 0.215), 30000, 2);
    const size_t lower_count = p.size();
    p.insert(p.end(), upper.begin(), upper.end());
    std::vector<uint8_t> rgb(3 * p.size(), 0);
    for (size_t i = 0; i < p.size(); ++i) rgb[3 * i + (i < lower_count ? 0 : 2)] = 255;
    ColorTransferStats stats;
    const std::vector<float> c = transfer_colors(view_of(p), view_of_colors(rgb), both, ColorTransferOptions(), stats);
    int checked = 0;
    for (size_t v = 0; v < both.vertices.size(); ++v) {
        const Vec3& q = both.vertices[v];
        if (std::abs(q.z()) > 0.02 || std::abs(q.x()) > 0.85 || std::abs(q.y()) > 0.85) continue;
        const bool lower = q.z() < 0;
        EXPECT_NEAR(c[3 * v + (lower ? 0 : 2)], 1.0f, 1e-6) << q.transpose();
        ++checked;
    }
    EXPECT_GT(checked, 300);
}

TEST(ColorTransfer, ReproducesALinearGradientOnTheMeshedSphere) {
    const std::vector<Vec3> p = sphere(60000);
    std::vector<double> rgb(3 * p.size());
    for (size_t i = 0; i < p.size(); ++i)
        for (int k = 0; k < 3; ++k) rgb[3 * i + size_t(k)] = 0.5 + 0.5 * p[i][k];
    Options options;
    options.target_faces = 2000;
    Report report;
    const Mesh mesh = quad_mesh(view_of(p), options, nullptr, report);
    ColorTransferStats stats;
    const std::vector<float> c = transfer_colors(view_of(p), view_of_colors(rgb), mesh, ColorTransferOptions(), stats);
    double error = 0.0;
    for (size_t v = 0; v < mesh.vertices.size(); ++v) {
        const Vec3 on = mesh.vertices[v].normalized();  // the function on the surface below the vertex
        for (int k = 0; k < 3; ++k) error += std::abs(double(c[3 * v + size_t(k)]) - (0.5 + 0.5 * on[k]));
    }
    error /= 3.0 * double(mesh.vertices.size());
    EXPECT_LT(error, 1.0 / 255.0);
    EXPECT_EQ(stats.from_samples, int64_t(mesh.vertices.size()));
}

TEST(ColorTransfer, SkipsRowsWithNonFiniteCoordinatesAndTheirColours) {
    const Mesh box = box_mesh(Vec3(-1, -1, -1), Vec3(1, 1, 1), std::array<int, 3>{6, 6, 6}.data());
    std::vector<Vec3> p = box_samples(Vec3(-1, -1, -1), Vec3(1, 1, 1), 8000);
    std::vector<double> rgb(3 * p.size(), 0.25);
    ColorTransferStats clean;
    const std::vector<float> expected = transfer_colors(view_of(p), view_of_colors(rgb), box, ColorTransferOptions(), clean);
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    // Rows whose point is not finite: their colours are garbage and must not be read or count.
    p.insert(p.begin() + 100, Vec3(nan, 0, 0));
    p.push_back(Vec3(0, inf, 0));
    rgb.insert(rgb.begin() + 300, {nan, 7.0, -1.0});
    rgb.insert(rgb.end(), {255.0, 255.0, 255.0});
    ColorTransferStats stats;
    const std::vector<float> got = transfer_colors(view_of(p), view_of_colors(rgb), box, ColorTransferOptions(), stats);
    EXPECT_EQ(stats.samples, clean.samples);
    EXPECT_EQ(got, expected);
    for (float x : got) EXPECT_NEAR(x, 0.25f, 1e-6);
}

TEST(ColorTransfer, SameResultForEveryThreadCountAndBothColourTypes) {
    const std::vector<Vec3> p = noisy(sphere(250000), 0.003);  // enough rows for several threads
    std::vector<uint8_t> bytes(3 * p.size());
    std::vector<double> floats(3 * p.size());
    for (size_t i = 0; i < p.size(); ++i)
        for (int k = 0; k < 3; ++k) {
            bytes[3 * i + size_t(k)] = uint8_t(std::lround(127.5 + 127.0 * std::sin(7.0 * p[i][k])));
            floats[3 * i + size_t(k)] = bytes[3 * i + size_t(k)] / 255.0;
        }
    Options mo;
    mo.target_faces = 1000;
    Report report;
    const Mesh mesh = quad_mesh(view_of(p), mo, nullptr, report);
    ColorTransferOptions one, two;
    one.threads = 1;
    two.threads = 2;
    ColorTransferStats s1, s2, s3;
    const std::vector<float> a = transfer_colors(view_of(p), view_of_colors(bytes), mesh, one, s1);
    const std::vector<float> b = transfer_colors(view_of(p), view_of_colors(bytes), mesh, two, s2);
    EXPECT_EQ(a, b);
    const std::vector<float> f = transfer_colors(view_of(p), view_of_colors(floats), mesh, two, s3);
    ASSERT_EQ(a.size(), f.size());
    for (size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], f[i], 1e-6);
}

TEST(ColorTransfer, VerticesFarFromEverySampleTakeTheirNeighboursColour) {
    // Samples on the top face only: the rest of the box has none within reach (a scan's hole the
    // fill-up closed) and takes the colour spreading from the top; RGBA passes through.
    const int n[3] = {8, 8, 8};
    const Mesh box = box_mesh(Vec3(-1, -1, -1), Vec3(1, 1, 1), n);
    Rng rng(5);
    std::vector<Vec3> p(5000);
    for (auto& q : p) q = Vec3(rng.uniform(-1, 1), rng.uniform(-1, 1), 1.0);
    std::vector<uint8_t> rgba(4 * p.size());
    for (size_t i = 0; i < p.size(); ++i) rgba[4 * i] = 200, rgba[4 * i + 1] = 100, rgba[4 * i + 2] = 50, rgba[4 * i + 3] = 255;
    ColorTransferStats stats;
    const std::vector<float> c = transfer_colors(view_of(p), view_of_colors(rgba, 4), box, ColorTransferOptions(), stats);
    ASSERT_EQ(c.size(), 4 * box.vertices.size());
    EXPECT_GT(stats.from_neighbors, 0);
    EXPECT_EQ(stats.from_samples + stats.from_neighbors, int64_t(box.vertices.size()));
    for (size_t v = 0; v < box.vertices.size(); ++v) {
        EXPECT_NEAR(c[4 * v], 200 / 255.0, 1e-6);
        EXPECT_NEAR(c[4 * v + 1], 100 / 255.0, 1e-6);
        EXPECT_NEAR(c[4 * v + 2], 50 / 255.0, 1e-6);
        EXPECT_NEAR(c[4 * v + 3], 1.0, 1e-6);
    }
}

TEST(ColorTransfer, RefusesBadColours) {
    const Mesh box = cube(Vec3(-0.5, -0.5, -0.5));
    const std::vector<Vec3> p = box_samples(Vec3(-0.5, -0.5, -0.5), Vec3(0.5, 0.5, 0.5), 500);
    ColorTransferStats stats;
    std::vector<double> scaled(3 * p.size(), 0.5);
    scaled[3 * 42 + 1] = 255.0;  // 0-255 passed as floats
    try {
        transfer_colors(view_of(p), view_of_colors(scaled), box, ColorTransferOptions(), stats);
        FAIL() << "expected InvalidInput";
    } catch (const InvalidInput& e) {
        EXPECT_NE(std::string(e.what()).find("row 42"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("0-1"), std::string::npos) << e.what();
    }
    std::vector<uint8_t> short_rows(3 * (p.size() - 1), 0);
    EXPECT_THROW(transfer_colors(view_of(p), view_of_colors(short_rows), box, ColorTransferOptions(), stats), InvalidInput);
    std::vector<uint8_t> two(2 * p.size(), 0);
    EXPECT_THROW(transfer_colors(view_of(p), view_of_colors(two, 2), box, ColorTransferOptions(), stats), InvalidInput);
    std::vector<Vec3> none(p.size(), Vec3::Constant(std::numeric_limits<double>::quiet_NaN()));
    std::vector<uint8_t> rgb(3 * p.size(), 0);
    EXPECT_THROW(transfer_colors(view_of(none), view_of_colors(rgb), box, ColorTransferOptions(), stats), InvalidInput);
    EXPECT_THROW(transfer_colors(view_of(p), view_of_colors(rgb), Mesh(), ColorTransferOptions(), stats), InvalidInput);
}
