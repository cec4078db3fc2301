// The k-d tree neighbour search of the area filter's nearest triangles (knn.h) against brute force.
#include <gtest/gtest.h>

#include <random>

#include "pipeline/correspondence/knn.h"

namespace recon {
namespace {

std::vector<Eigen::Vector3d> RandomCloud(int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<Eigen::Vector3d> p(n);
  for (auto& x : p) x = Eigen::Vector3d(u(rng), 0.75 * u(rng), 2.0 + u(rng));
  return p;
}

TEST(CorrespondenceKnn, KdTreeEqualsBruteForceOnRandomClouds) {
  for (int n : {2, 3, 9, 10, 57, 400, 1500}) {
    const std::vector<Eigen::Vector3d> p = RandomCloud(n, 100 + n);
    for (int k : {1, 2, 9, 20}) {
      if (k > n - 1) continue;
      std::vector<int> fast, slow;
      NearestNeighbours(p, k, &fast);
      NearestNeighboursBruteForce(p, k, &slow);
      EXPECT_EQ(fast, slow) << "n " << n << " k " << k;
    }
  }
}

TEST(CorrespondenceKnn, TiesAndDuplicatesGoToTheSmallerIndex) {
  // A 6 x 6 x 2 integer grid (many equal distances), every point twice, plus a surface-like sheet.
  std::vector<Eigen::Vector3d> p;
  for (int rep = 0; rep < 2; ++rep)
    for (int x = 0; x < 6; ++x)
      for (int y = 0; y < 6; ++y)
        for (int z = 0; z < 2; ++z) p.emplace_back(0.1 * x, 0.1 * y, 1.0 + 0.1 * z);
  for (int i = 0; i < 200; ++i) p.emplace_back(0.01 * (i % 20), 0.01 * (i / 20), 2.0);
  for (int k : {1, 5, 9}) {
    std::vector<int> fast, slow;
    NearestNeighbours(p, k, &fast);
    NearestNeighboursBruteForce(p, k, &slow);
    EXPECT_EQ(fast, slow) << "k " << k;
  }
  // Point 0's duplicate (index 72) is its nearest neighbour at distance 0.
  std::vector<int> nn;
  NearestNeighbours(p, 1, &nn);
  EXPECT_EQ(nn[0], 72);
  EXPECT_EQ(nn[72], 0);
}

TEST(CorrespondenceKnn, NeverReturnsThePointItself) {
  const std::vector<Eigen::Vector3d> p = RandomCloud(300, 4);
  std::vector<int> nn;
  NearestNeighbours(p, 8, &nn);
  for (int a = 0; a < 300; ++a)
    for (int m = 0; m < 8; ++m) EXPECT_NE(nn[a * 8 + m], a);
}

}  // namespace
}  // namespace recon
