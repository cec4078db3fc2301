// Dense RGB-D alignment (registration/dense_rgbd.h) on rendered synthetic frames with exact poses,
// and the truncated depth cost the hybrid alignment ranks candidates by.
#include "pipeline/registration/dense_rgbd.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pipeline/registration/cloud.h"
#include "pipeline/sources/synthetic.h"

namespace recon {
namespace {

// Frames i and j of a noisy middle-preset trail and their true j_from_i.
struct RenderedPair {
  Frame a, b;
  Rigid3d truth;
};
RenderedPair Render(int i, int j) {
  SyntheticOptions o;
  o.num_frames = j + 1;
  o.noise.enabled = true;
  const SyntheticSession s(o);
  RenderedPair p{s.MakeFrame(i), s.MakeFrame(j), {}};
  p.truth = s.trajectory()[j].Inverse() * s.trajectory()[i];
  return p;
}

double TransErr(const Rigid3d& a, const Rigid3d& b) { return (a.Inverse() * b).translation.norm(); }
double RotErrDeg(const Rigid3d& a, const Rigid3d& b) { return (a.Inverse() * b).AngleRad() * 180 / M_PI; }

TEST(DenseRgbd, RecoversAStepFromTheNeighbourMotionAndRefinesAnOffGuess) {
  // One trail step (1.5 cm) from identity, as for a failed pair with a static neighbour.
  const RenderedPair one = Render(0, 1);
  const DenseRgbdResult r1 = AlignDenseRgbd(one.a, one.b, Rigid3d());
  ASSERT_TRUE(r1.ok) << r1.status;
  EXPECT_LT(TransErr(r1.j_from_i, one.truth), 0.002);
  EXPECT_LT(RotErrDeg(r1.j_from_i, one.truth), 0.1);
  // Two steps (3 cm) from a guess 1.5 cm and 0.6 deg off, as from a weak feature fit.
  const RenderedPair two = Render(0, 2);
  const Rigid3d off(Eigen::Quaterniond(Eigen::AngleAxisd(0.6 * M_PI / 180, Eigen::Vector3d(0.3, 1, 0).normalized())),
                    Eigen::Vector3d(0.012, -0.006, 0.006));
  const Rigid3d guess = off * two.truth;
  ASSERT_GT(TransErr(guess, two.truth), 0.01);
  const DenseRgbdResult r2 = AlignDenseRgbd(two.a, two.b, guess);
  ASSERT_TRUE(r2.ok) << r2.status;
  EXPECT_LT(TransErr(r2.j_from_i, two.truth), 0.002);
  EXPECT_LT(RotErrDeg(r2.j_from_i, two.truth), 0.1);
}

TEST(DenseRgbd, TheSharedCostPrefersTheTrueMotion) {
  const RenderedPair p = Render(0, 4);
  IcpOptions icp;
  const RegistrationCloud src = CloudFromDepth(p.a.depth_m, p.a.intrinsics, icp.cloud);
  const RegistrationCloud dst = CloudFromDepth(p.b.depth_m, p.b.intrinsics, icp.cloud);
  const double r = icp.max_correspondence_distance_m;
  const double truth = TruncatedAlignmentCost(ScoreAlignment(src, dst, p.truth, icp), r);
  const double off = TruncatedAlignmentCost(ScoreAlignment(src, dst, Rigid3d(), icp), r);
  EXPECT_LT(truth, off);
  EXPECT_GE(truth, 0.0);
  EXPECT_LE(off, 1.0);
  // No points: the worst cost; a perfect score: zero.
  EXPECT_EQ(TruncatedAlignmentCost(IcpResult{}, r), 1.0);
  IcpResult perfect;
  perfect.num_source_points = 10;
  perfect.fitness = 1.0;
  EXPECT_EQ(TruncatedAlignmentCost(perfect, r), 0.0);
}

TEST(DenseRgbd, MismatchedImagesFailWithTheGuess) {
  RenderedPair p = Render(0, 1);
  p.b.depth_m = cv::Mat();
  const Rigid3d guess(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.01, 0, 0));
  const DenseRgbdResult r = AlignDenseRgbd(p.a, p.b, guess);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.j_from_i.translation, guess.translation);
}

}  // namespace
}  // namespace recon
