// The sensor estimate's pieces on data with known truth: the depth-noise likelihood recovers the
// coefficient correspondences were drawn with, the profile minimum and its fallbacks, the
// artifact's round trip and its errors.
#include "pipeline/registration/sensor_estimate.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <random>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

// n correspondences of points 0.6-3 m in front of the camera under a fixed motion, each residual
// drawn from the model's own covariance with coefficient c.
std::vector<FittedCorrespondence> Drawn(double c, int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(-1.0, 1.0), depth(0.6, 3.0);
  std::normal_distribution<double> gauss;
  const Intrinsics k;
  PointNoiseModel noise;
  noise.depth_sigma_coeff_per_m = c;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.05, Eigen::Vector3d(0.3, 1, 0.2).normalized()).toRotationMatrix();
  const Eigen::Vector3d t(0.03, -0.01, 0.02);
  std::vector<FittedCorrespondence> out;
  for (int i = 0; i < n; ++i) {
    const double z = depth(rng);
    const Eigen::Vector3d src(uni(rng) * 0.5 * z, uni(rng) * 0.4 * z, z);
    const Eigen::Vector3d dst_true = R * src + t;
    const Eigen::Matrix3d C = noise.ResidualCovariance(src, dst_true, R, k);
    const Eigen::Vector3d w(gauss(rng), gauss(rng), gauss(rng));
    out.push_back({src, dst_true - Eigen::LLT<Eigen::Matrix3d>(C).matrixL() * w, R, t});
  }
  return out;
}

TEST(SensorEstimate, DepthNoiseLikelihoodRecoversTheDrawnCoefficient) {
  const SensorEstimateOptions o;
  for (double c : {3e-3, 1e-2, 4e-2}) {
    const EstimatedParameter p = EstimateDepthNoise(Drawn(c, 4000, 7), Intrinsics(), PointNoiseModel(), 1e-4, 0.15, o);
    ASSERT_TRUE(p.estimated) << p.note;
    EXPECT_NEAR(p.value, c, 0.1 * c);
    EXPECT_GT(p.sigma, 0.0);
    EXPECT_LT(p.sigma, 0.1 * c);
  }
}

TEST(SensorEstimate, DepthNoiseNeedsEnoughCorrespondences) {
  SensorEstimateOptions o;
  o.min_correspondences = 500;
  PointNoiseModel noise;
  noise.depth_sigma_coeff_per_m = 2e-3;
  const EstimatedParameter p = EstimateDepthNoise(Drawn(1e-2, 100, 3), Intrinsics(), noise, 1e-4, 0.15, o);
  EXPECT_FALSE(p.estimated);
  EXPECT_EQ(p.value, 2e-3);  // the session's value stays
  EXPECT_NE(p.note.find("too few"), std::string::npos) << p.note;
}

TEST(SensorEstimate, ProfileMinimumIsTheParabolasVertex) {
  std::vector<std::pair<double, double>> profile;
  for (int k = 0; k < 7; ++k) {
    const double x = 0.01 * k;
    profile.push_back({x, 5e5 * (x - 0.023) * (x - 0.023) + 100});
  }
  const EstimatedParameter p = MinimumOfProfile(profile, 0.0, 2.0, 0.01);
  ASSERT_TRUE(p.estimated) << p.note;
  EXPECT_NEAR(p.value, 0.023, 1e-9);
  EXPECT_NEAR(p.sigma, 1.0 / std::sqrt(2 * 5e5), 1e-9);  // NLL'' = 2a
}

TEST(SensorEstimate, FlatOrWeakProfileKeepsTheFallback) {
  std::vector<std::pair<double, double>> flat, weak;
  for (int k = 0; k < 7; ++k) {
    flat.push_back({0.01 * k, 100 + 0.1 * k});
    weak.push_back({0.01 * k, 100 + 500 * (0.01 * k - 0.03) * (0.01 * k - 0.03)});
  }
  const EstimatedParameter a = MinimumOfProfile(flat, 0.02, 2.0, 0.01);
  EXPECT_FALSE(a.estimated);
  EXPECT_EQ(a.value, 0.02);
  EXPECT_NE(a.note.find("not constrained"), std::string::npos) << a.note;
  const EstimatedParameter b = MinimumOfProfile(weak, 0.02, 1e-3, 0.01);  // range passes, sigma 0.03 s does not
  EXPECT_FALSE(b.estimated);
  EXPECT_EQ(b.value, 0.02);
  EXPECT_NE(b.note.find("sigma"), std::string::npos) << b.note;
}

TEST(SensorEstimate, ArtifactRoundTripAndErrors) {
  testing::TempDir d;
  SensorEstimate e;
  e.correspondences = 1234;
  e.colour_readout_s = MinimumOfProfile({{0, 3}, {0.01, 1}, {0.02, 3}}, 0, 0.5, 1.0);
  e.depth_readout_s = e.colour_readout_s;
  e.depth_readout_s.note = "tied to the colour readout";
  e.depth_sigma_coeff_per_m.value = 0.0125;
  e.depth_sigma_coeff_per_m.note = "fixed by the job";
  const std::string path = d / "sensor_estimate.yaml";
  WriteFileAtomic(path, FormatSensorEstimate(e));
  const SensorEstimate r = ReadSensorEstimate(path);
  EXPECT_EQ(r.correspondences, 1234);
  EXPECT_NEAR(r.colour_readout_s.value, 0.01, 1e-9);
  EXPECT_TRUE(r.colour_readout_s.estimated);
  EXPECT_NEAR(r.depth_sigma_coeff_per_m.value, 0.0125, 1e-9);
  EXPECT_FALSE(r.depth_sigma_coeff_per_m.estimated);
  SensorTiming timing;
  PointNoiseModel noise;
  ApplySensorEstimate(r, &timing, &noise);
  EXPECT_NEAR(timing.colour_readout_s, 0.01, 1e-9);
  EXPECT_NEAR(timing.depth_readout_s, 0.01, 1e-9);
  EXPECT_NEAR(noise.depth_sigma_coeff_per_m, 0.0125, 1e-9);
  // Missing, truncated, a negative value: InputError naming the file.
  EXPECT_THROW(ReadSensorEstimate(d / "none.yaml"), InputError);
  WriteFileAtomic(d / "cut.yaml", "correspondences: 3\ncolour_readout_s: {value: 0.01");
  EXPECT_THROW(ReadSensorEstimate(d / "cut.yaml"), InputError);
  std::string text = FormatSensorEstimate(e);
  text.replace(text.find("value: 0.0125"), 13, "value: -1");
  WriteFileAtomic(d / "neg.yaml", text);
  try {
    ReadSensorEstimate(d / "neg.yaml");
    FAIL() << "negative coefficient accepted";
  } catch (const InputError& ex) {
    EXPECT_NE(std::string(ex.what()).find("neg.yaml"), std::string::npos) << ex.what();
  }
}

}  // namespace
}  // namespace recon
