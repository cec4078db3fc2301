// WithRadiusNormals (registration/cloud.h): PCA normals of a radius neighbourhood.
#include <gtest/gtest.h>

#include <random>

#include "pipeline/registration/cloud.h"

namespace recon {
namespace {

// A noisy wall 2 m in front of the origin (z = 2, 1 cm noise along z) on a 2 cm grid, and one
// isolated point: the radius normals must point back at the origin, be far closer to the wall's
// normal than a 3 x 3-neighbour estimate on the same noise would be, and the isolated point is dropped.
TEST(CloudNormals, RadiusNormalsOfANoisyWallFaceTheOriginAndDropIsolatedPoints) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 0.01);
  RegistrationCloud c;
  for (int i = -25; i <= 25; ++i)
    for (int j = -25; j <= 25; ++j) c.points.emplace_back(0.02 * i, 0.02 * j, 2.0 + noise(rng));
  c.points.emplace_back(5.0, 5.0, 5.0);
  const RegistrationCloud small = WithRadiusNormals(c, 0.035, 6);  // about the 3 x 3 grid neighbours
  const RegistrationCloud wide = WithRadiusNormals(c, 0.1, 6);
  ASSERT_EQ(wide.size(), c.size() - 1);
  ASSERT_TRUE(wide.has_normals());
  double sum_wide = 0, sum_small = 0;
  for (size_t k = 0; k < wide.size(); ++k) {
    EXPECT_LT(wide.normals[k].z(), 0.0) << k;  // towards the origin
    EXPECT_NEAR(wide.normals[k].norm(), 1.0, 1e-12);
    sum_wide += std::acos(std::min(1.0, -wide.normals[k].z()));
  }
  for (size_t k = 0; k < small.size(); ++k) sum_small += std::acos(std::min(1.0, std::abs(small.normals[k].z())));
  ASSERT_GT(small.size(), c.size() / 2);
  const double mean_wide_deg = sum_wide / wide.size() * 180 / M_PI;
  const double mean_small_deg = sum_small / small.size() * 180 / M_PI;
  EXPECT_LT(mean_wide_deg, 5.0);
  EXPECT_LT(mean_wide_deg, 0.5 * mean_small_deg) << mean_small_deg;
  // Deterministic: the same cloud gives the same bytes.
  const RegistrationCloud again = WithRadiusNormals(c, 0.1, 6);
  for (size_t k = 0; k < wide.size(); ++k) ASSERT_EQ(again.normals[k], wide.normals[k]);
}

}  // namespace
}  // namespace recon
