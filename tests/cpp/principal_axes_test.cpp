// Section 5.1: robust principal axes (iteratively reweighted covariance) and the frames that
// nodes below an alignment node derive from them.
#include "principal_axes.h"

#include "clouds.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>

using namespace scanquad;
using namespace scanquad::test;

namespace {

Eigen::Matrix3d some_rotation(double angle = 0.7, const Vec3& axis = Vec3(1, 2, 3)) {
    return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
}

double degrees_between_lines(const Vec3& a, const Vec3& b) {
    return std::acos(std::min(1.0, std::abs(a.normalized().dot(b.normalized())))) * 180.0 / M_PI;
}

// An ellipsoid surface with a bump on one side: no symmetry, so the axes' signs are defined.
std::vector<Vec3> lopsided_ellipsoid(int64_t n, uint64_t seed = 11) {
    std::vector<Vec3> p = ellipsoid(n, Vec3(3, 2, 1), seed);
    for (auto& q : p)
        if (q.x() > 1.5 && q.y() > 0) q *= 1.3;
    return p;
}

void expect_rotation(const Eigen::Matrix3d& R) {
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-9);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-9);
}

}  // namespace

TEST(PrincipalAxes, RecoversTheAxesOfAnEllipsoidInDecreasingOrder) {
    const Eigen::Matrix3d R = some_rotation();
    const auto pts = to_float(rotated(ellipsoid(20000, Vec3(3, 2, 1)), R));
    const PrincipalAxes pa = robust_principal_axes(pts.data(), int64_t(pts.size()));
    ASSERT_TRUE(pa.ok);
    expect_rotation(pa.axes);
    for (int k = 0; k < 3; ++k) EXPECT_LT(degrees_between_lines(pa.axes.col(k), R.col(k)), 1.0) << k;
    EXPECT_GT(pa.variances[0], pa.variances[1]);
    EXPECT_GT(pa.variances[1], pa.variances[2]);
    EXPECT_LT(pa.center.norm(), 0.05);
}

TEST(PrincipalAxes, RotatedSamplesGiveTheRotatedFrame) {
    const std::vector<Vec3> base = lopsided_ellipsoid(8000);
    const auto a = to_float(base);
    const PrincipalAxes pa = robust_principal_axes(a.data(), int64_t(a.size()));
    ASSERT_TRUE(pa.ok);
    for (int r = 0; r < 5; ++r) {
        const Eigen::Matrix3d R = some_rotation(0.3 + 1.1 * r, Vec3(r - 2.0, 1.0, 0.5 * r + 0.1));
        const auto b = to_float(rotated(base, R));
        const PrincipalAxes pb = robust_principal_axes(b.data(), int64_t(b.size()));
        ASSERT_TRUE(pb.ok);
        // Same axes, same order and same signs: a rotated cloud yields the rotated frame.
        EXPECT_LT((pb.axes - R * pa.axes).norm(), 1e-3) << r;
        EXPECT_LT((pb.center - R * pa.center).norm(), 1e-4) << r;
        EXPECT_LT((pb.variances - pa.variances).norm(), 1e-4 * pa.variances[0]) << r;
    }
}

TEST(PrincipalAxes, SignConventionPointsTheHeavierTailForward) {
    // Samples of a segment along x with a long tail towards +x: the first axis points to +x,
    // whichever way the samples are listed.
    std::vector<Vec3> p;
    Rng rng(3);
    for (int i = 0; i < 3000; ++i) {
        const double u = rng.uniform();
        p.emplace_back(5.0 * u * u * u, 0.3 * rng.normal(), 0.1 * rng.normal());
    }
    for (const double flip : {1.0, -1.0}) {
        std::vector<Vec3> q = p;
        for (auto& v : q) v.x() = flip * v.x() + 7.0;  // mirrored copy: the tail points to -x
        const auto f = to_float(q);
        const PrincipalAxes pa = robust_principal_axes(f.data(), int64_t(f.size()));
        ASSERT_TRUE(pa.ok);
        EXPECT_GT(flip * pa.axes(0, 0), 0.99);
        expect_rotation(pa.axes);
    }
}

TEST(PrincipalAxes, ResistsOutliers) {
    // A long ellipsoid along x plus 8% outliers in a far cluster off to one side: the plain
    // covariance's main axis swings towards the cluster, the robust one stays on the shape.
    std::vector<Vec3> p = ellipsoid(10000, Vec3(4, 1, 0.5));
    Rng rng(9);
    for (int i = 0; i < 800; ++i) p.emplace_back(Vec3(2, 9, 0) + 0.2 * Vec3(rng.normal(), rng.normal(), rng.normal()));
    const auto f = to_float(p);
    const PrincipalAxes pa = robust_principal_axes(f.data(), int64_t(f.size()));
    ASSERT_TRUE(pa.ok);
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> plain(pa.plain_covariance);
    const double plain_error = degrees_between_lines(plain.eigenvectors().col(2), Vec3::UnitX());
    const double robust_error = degrees_between_lines(pa.axes.col(0), Vec3::UnitX());
    EXPECT_GT(plain_error, 20.0);
    EXPECT_LT(robust_error, 0.5 * plain_error);
    EXPECT_LT(robust_error, 15.0);
}

TEST(PrincipalAxes, ResistsNoise) {
    const Eigen::Matrix3d R = some_rotation(1.2);
    const auto pts = to_float(rotated(noisy(ellipsoid(10000, Vec3(3, 2, 1)), 0.05), R));
    const PrincipalAxes pa = robust_principal_axes(pts.data(), int64_t(pts.size()));
    ASSERT_TRUE(pa.ok);
    for (int k = 0; k < 3; ++k) EXPECT_LT(degrees_between_lines(pa.axes.col(k), R.col(k)), 2.0) << k;
}

TEST(PrincipalAxes, IsDeterministic) {
    const auto pts = to_float(noisy(lopsided_ellipsoid(5000), 0.02));
    const PrincipalAxes a = robust_principal_axes(pts.data(), int64_t(pts.size()));
    const PrincipalAxes b = robust_principal_axes(pts.data(), int64_t(pts.size()));
    EXPECT_EQ(a.axes, b.axes);
    EXPECT_EQ(a.center, b.center);
    EXPECT_EQ(a.covariance, b.covariance);
}

TEST(PrincipalAxes, DegenerateSamples) {
    std::vector<Vec3f> one{Vec3f(1, 2, 3)};
    EXPECT_FALSE(robust_principal_axes(one.data(), 1).ok);
    std::vector<Vec3f> same(50, Vec3f(1, 2, 3));
    EXPECT_FALSE(robust_principal_axes(same.data(), 50).ok);
    // Planar and collinear samples still give a rotation, the normal (or line) well placed.
    const auto flat = to_float(flat_square(2000));
    const PrincipalAxes pf = robust_principal_axes(flat.data(), int64_t(flat.size()));
    ASSERT_TRUE(pf.ok);
    expect_rotation(pf.axes);
    EXPECT_GT(std::abs(pf.axes(2, 2)), 0.9999);
    const auto line = to_float(segment(500, Vec3(0, 0, 0), Vec3(1, 2, 2)));
    const PrincipalAxes pl = robust_principal_axes(line.data(), int64_t(line.size()));
    ASSERT_TRUE(pl.ok);
    expect_rotation(pl.axes);
    EXPECT_LT(degrees_between_lines(pl.axes.col(0), Vec3(1, 2, 2)), 0.01);
}

TEST(PrincipalAxes, CovarianceOf) {
    std::vector<Vec3f> p{Vec3f(0, 0, 0), Vec3f(2, 0, 0), Vec3f(0, 4, 0), Vec3f(2, 4, 0)};
    const Eigen::Matrix3d c = covariance_of(p.data(), 4);
    EXPECT_NEAR(c(0, 0), 1.0, 1e-12);
    EXPECT_NEAR(c(1, 1), 4.0, 1e-12);
    EXPECT_NEAR(c(0, 1), 0.0, 1e-12);
    EXPECT_NEAR(c(2, 2), 0.0, 1e-12);
}

TEST(FollowPrincipalAxes, IsotropicNodesKeepTheInheritedFrame) {
    const auto pts = to_float(sphere(5000));
    const PrincipalAxes pa = robust_principal_axes(pts.data(), int64_t(pts.size()));
    const Eigen::Matrix3d inherited = some_rotation(0.4);
    EXPECT_EQ(follow_principal_axes(pa, inherited), inherited);
}

TEST(FollowPrincipalAxes, LineLikeNodesTurnTheNearestAxisOntoTheirLongAxis) {
    const Eigen::Matrix3d inherited = Eigen::Matrix3d::Identity();
    const Vec3 dir = Eigen::AngleAxisd(0.5, Vec3::UnitZ()) * Vec3::UnitX();  // 28.6 deg off x in the xy plane
    std::vector<Vec3> p = ellipsoid(4000, Vec3(5, 1, 1));
    p = rotated(p, Eigen::AngleAxisd(0.5, Vec3::UnitZ()).toRotationMatrix());
    const auto f = to_float(p);
    const PrincipalAxes pa = robust_principal_axes(f.data(), int64_t(f.size()));
    const Eigen::Matrix3d frame = follow_principal_axes(pa, inherited);
    expect_rotation(frame);
    EXPECT_LT(degrees_between_lines(frame.col(0), dir), 1.0);
    EXPECT_GT(frame.col(0).dot(Vec3::UnitX()), 0.0);  // inherited sign kept
    EXPECT_LT(degrees_between_lines(frame.col(2), Vec3::UnitZ()), 1.0);  // the smallest turn: about z
    EXPECT_NEAR(frame_angle(frame, inherited) * 180.0 / M_PI, 28.6, 1.0);
}

TEST(FollowPrincipalAxes, FlatNodesAlignTheirNormalAndKeepTheInheritedInPlaneAxes) {
    // A disk (isotropic in its plane) tilted 20 degrees about x: the frame turns about x only.
    std::vector<Vec3> p;
    Rng rng(5);
    while (p.size() < 3000) {
        const Vec3 q(rng.uniform(-1, 1), rng.uniform(-1, 1), 0.0);
        if (q.norm() <= 1.0) p.push_back(q);
    }
    const Eigen::Matrix3d tilt = Eigen::AngleAxisd(20.0 * M_PI / 180.0, Vec3::UnitX()).toRotationMatrix();
    const auto f = to_float(rotated(p, tilt));
    const PrincipalAxes pa = robust_principal_axes(f.data(), int64_t(f.size()));
    const Eigen::Matrix3d frame = follow_principal_axes(pa, Eigen::Matrix3d::Identity());
    EXPECT_LT(degrees_between_lines(frame.col(2), tilt.col(2)), 1.0);
    EXPECT_LT(degrees_between_lines(frame.col(0), Vec3::UnitX()), 1.0);
}

TEST(FollowPrincipalAxes, IsEquivariant) {
    const auto base = lopsided_ellipsoid(6000);
    const auto a = to_float(base);
    const Eigen::Matrix3d inherited = some_rotation(0.2, Vec3(0, 1, 1));
    const Eigen::Matrix3d fa = follow_principal_axes(robust_principal_axes(a.data(), int64_t(a.size())), inherited);
    const Eigen::Matrix3d R = some_rotation(2.1, Vec3(3, -1, 2));
    const auto b = to_float(rotated(base, R));
    const Eigen::Matrix3d fb = follow_principal_axes(robust_principal_axes(b.data(), int64_t(b.size())), R * inherited);
    EXPECT_LT((fb - R * fa).norm(), 1e-3);
}

TEST(FollowPrincipalAxes, FrameAngle) {
    const Eigen::Matrix3d a = some_rotation(0.3);
    EXPECT_NEAR(frame_angle(a, a), 0.0, 1e-6);
    EXPECT_NEAR(frame_angle(a, Eigen::AngleAxisd(0.25, Vec3(0, 0, 1)).toRotationMatrix() * a), 0.25, 1e-9);
}

namespace {

// #n samples of a cylinder of `radius` about the z axis, z in [z0, z1].
std::vector<Vec3> cylinder_piece(int64_t n, double radius, double z0, double z1, uint64_t seed = 21) {
    Rng rng(seed);
    std::vector<Vec3> p(static_cast<size_t>(n));
    for (auto& q : p) {
        const double t = rng.uniform(0, 2 * M_PI);
        q = Vec3(radius * std::cos(t), radius * std::sin(t), rng.uniform(z0, z1));
    }
    return p;
}

}  // namespace

TEST(SampledNormals, NormalTensorOfATubeHasItsAxisAsLeastDirection) {
    // A short ring of a long tube: its covariance is nearly isotropic, but its normals never
    // point along the tube.
    const auto cloud = to_float(cylinder_piece(20000, 1.0, -5, 5));
    const SampledNormals normals(cloud);
    const auto ring = to_float(cylinder_piece(3000, 1.0, -1.15, 1.15, 22));
    const Eigen::Matrix3d t = normals.tensor(ring.data(), int64_t(ring.size()));
    EXPECT_NEAR(t.trace(), 1.0, 1e-9);
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(t);
    EXPECT_LT(eig.eigenvalues()[0], 0.01);
    EXPECT_GT(eig.eigenvalues()[1], 0.4);
    EXPECT_LT(degrees_between_lines(eig.eigenvectors().col(0), Vec3::UnitZ()), 2.0);
    // No samples, or a cloud too small for normals: a zero tensor.
    EXPECT_EQ(normals.tensor(ring.data(), 0), Eigen::Matrix3d::Zero());
    const std::vector<Vec3f> two{Vec3f(0, 0, 0), Vec3f(1, 0, 0)};
    EXPECT_EQ(SampledNormals(two).tensor(two.data(), 2), Eigen::Matrix3d::Zero());
}

TEST(FollowFeatureAxes, ARingOfATubeTurnsAnAxisOntoTheTube) {
    // The inherited frame is 14 degrees off the tube (as in a bent tube, where a segment inherits
    // the frame of its longer parent): the ring's own covariance cannot tell, its normals can.
    const auto cloud = to_float(cylinder_piece(20000, 1.0, -5, 5));
    const SampledNormals normals(cloud);
    const auto ring = to_float(cylinder_piece(3000, 1.0, -1.15, 1.15, 22));
    const PrincipalAxes pa = robust_principal_axes(ring.data(), int64_t(ring.size()));
    ASSERT_TRUE(pa.ok);
    const Eigen::Matrix3d inherited = Eigen::AngleAxisd(14.0 * M_PI / 180.0, Vec3::UnitX()).toRotationMatrix();
    const Eigen::Matrix3d covariance_only = follow_principal_axes(pa, inherited);
    EXPECT_GT(degrees_between_lines(covariance_only.col(2), Vec3::UnitZ()), 10.0);
    const Eigen::Matrix3d frame =
        follow_feature_axes(pa, normals.tensor(ring.data(), int64_t(ring.size())), inherited);
    expect_rotation(frame);
    EXPECT_LT(degrees_between_lines(frame.col(2), Vec3::UnitZ()), 2.0);
    EXPECT_GT(frame.col(2).dot(inherited.col(2)), 0.0);  // the inherited column and sign kept
    EXPECT_NEAR(frame_angle(frame, inherited) * 180.0 / M_PI, 14.0, 2.0);  // the smallest turn
}

TEST(FollowFeatureAxes, ACurvedPatchFollowsItsStraightDirectionAndItsNormal) {
    // A 60-degree strip of a tube, square in extent (in-plane variances alike): one axis along
    // the tube, one on the mean normal (x), whatever the inherited frame's in-plane turn.
    std::vector<Vec3> patch;
    Rng rng(23);
    while (patch.size() < 2000) {
        const double t = rng.uniform(-M_PI / 6, M_PI / 6);
        patch.emplace_back(std::cos(t), std::sin(t), rng.uniform(-0.5, 0.5));
    }
    const auto cloud = to_float(cylinder_piece(20000, 1.0, -5, 5));
    const SampledNormals normals(cloud);
    const auto f = to_float(patch);
    const PrincipalAxes pa = robust_principal_axes(f.data(), int64_t(f.size()));
    const Eigen::Matrix3d inherited = Eigen::AngleAxisd(0.6, Vec3::UnitX()).toRotationMatrix();
    const Eigen::Matrix3d frame = follow_feature_axes(pa, normals.tensor(f.data(), int64_t(f.size())), inherited);
    expect_rotation(frame);
    double along = 90, across = 90;
    for (int k = 0; k < 3; ++k) {
        along = std::min(along, degrees_between_lines(frame.col(k), Vec3::UnitZ()));
        across = std::min(across, degrees_between_lines(frame.col(k), Vec3::UnitX()));
    }
    EXPECT_LT(along, 2.0);
    EXPECT_LT(across, 2.0);
}

TEST(FollowFeatureAxes, WithoutAFeatureAxisItIsFollowPrincipalAxes) {
    // A sphere's normals turn equally in every direction; a plane's not at all; an empty tensor
    // says nothing: each gives follow_principal_axes.
    const auto ball = to_float(sphere(20000));
    const SampledNormals round(ball);
    const auto cap = to_float(sphere(3000, 1.0, Vec3::Zero(), 31));
    std::vector<Vec3f> near_pole;
    for (const Vec3f& p : cap)
        if (p.z() > 0.7f) near_pole.push_back(p);
    const PrincipalAxes pc = robust_principal_axes(near_pole.data(), int64_t(near_pole.size()));
    const Eigen::Matrix3d inherited = some_rotation(0.4);
    EXPECT_EQ(follow_feature_axes(pc, round.tensor(near_pole.data(), int64_t(near_pole.size())), inherited),
              follow_principal_axes(pc, inherited));
    const auto flat = to_float(flat_square(3000));
    const SampledNormals plane(flat);
    const PrincipalAxes pf = robust_principal_axes(flat.data(), int64_t(flat.size()));
    EXPECT_EQ(follow_feature_axes(pf, plane.tensor(flat.data(), int64_t(flat.size())), inherited),
              follow_principal_axes(pf, inherited));
    EXPECT_EQ(follow_feature_axes(pf, Eigen::Matrix3d::Zero(), inherited), follow_principal_axes(pf, inherited));
}

TEST(FollowFeatureAxes, IsEquivariantAndDeterministic) {
    std::vector<Vec3> base = cylinder_piece(20000, 1.0, -5, 5);
    for (auto& p : base)
        if (p.x() > 0.5) p.x() *= 1.2;  // no symmetry
    const Eigen::Matrix3d R = some_rotation(2.1, Vec3(3, -1, 2));
    const Eigen::Matrix3d inherited = some_rotation(0.25, Vec3(1, 1, 0));
    auto frame_for = [&](const std::vector<Vec3>& pts, const Eigen::Matrix3d& parent) {
        const auto f = to_float(pts);
        const SampledNormals normals(f);
        const int64_t b = 4000, n = 3000;  // a piece of the strided cloud
        const PrincipalAxes pa = robust_principal_axes(f.data() + b, n);
        return follow_feature_axes(pa, normals.tensor(f.data() + b, n), parent);
    };
    const Eigen::Matrix3d fa = frame_for(base, inherited);
    EXPECT_EQ(fa, frame_for(base, inherited));
    EXPECT_LT((frame_for(rotated(base, R), R * inherited) - R * fa).norm(), 1e-3);
}
