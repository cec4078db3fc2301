#include "pipeline/eval/trajectory_metrics.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "pipeline/core/error.h"

namespace recon {
namespace {

constexpr double kDeg = M_PI / 180.0;

StampedPose Pose(double t, const Eigen::Vector3d& p, const Eigen::Quaterniond& q = Eigen::Quaterniond::Identity()) {
  StampedPose s;
  s.timestamp_s = t;
  s.world_from_cam = Rigid3d(q, p);
  return s;
}

Eigen::Quaterniond Rot(double deg, const Eigen::Vector3d& axis) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(deg * kDeg, axis.normalized()));
}

// Hand-computed example. Ground truth: positions c + g_k with c = (1, 2, 0.5) and
//   g = (-1, 0, 0), (0, -1, 0), (2, 0, 0), (-1, 1, 0)   (sum 0: c is the centroid)
// at t = 0, 0.5, 1.0, 1.5 s, arbitrary orientations R_k; three more GT poses at 0.25, 0.75,
// 1.25 s that no estimate is near. Estimate: c + 1.1 g_k (scaled 10 % about c), same R_k,
// stamped 4 ms later.
// ATE (SE(3)): the cross-covariance 1.1 * sum g g^T is symmetric PSD, so the best rotation is I
// and the centroids coincide: the alignment is the identity and e_k = 0.1 |g_k| =
//   0.1, 0.1, 0.2, 0.1 sqrt(2) = 0.141421.
//   rmse = sqrt((0.01 + 0.01 + 0.04 + 0.02) / 4) = sqrt(0.02) = 0.141421
//   mean = (0.1 + 0.1 + 0.2 + 0.141421) / 4 = 0.135355, median = (0.1 + 0.141421) / 2 = 0.120711
//   std = sqrt(0.02 - 0.1353553^2) = sqrt(0.00167893) = 0.0409748, min 0.1, max 0.2 (pose 2).
// RPE (orientations equal, so the rotation error is 0 and the translation error is 0.1 |g_m - g_k|):
//   1 frame: |g1-g0| = sqrt 2, |g2-g1| = sqrt 5, |g3-g2| = sqrt 10 -> 0.141421, 0.223607, 0.316228
//     rmse = 0.1 sqrt(17/3) = 0.238048, mean = 0.6812559 / 3 = 0.227085, median = 0.223607, max 0.316228 (2 -> 3).
//   1 s: pairs (0, 2), (1, 3) (t = 1.0 + 1 s has no partner within 0.1 s): |g2-g0| = 3,
//     |g3-g1| = sqrt 5 -> 0.3, 0.223607; rmse = 0.1 sqrt(7) = 0.264575, mean = 0.261803, max 0.3.
struct Example {
  std::vector<StampedPose> gt, est;
  Example() {
    const Eigen::Vector3d c(1, 2, 0.5);
    const std::vector<Eigen::Vector3d> g = {{-1, 0, 0}, {0, -1, 0}, {2, 0, 0}, {-1, 1, 0}};
    const std::vector<Eigen::Quaterniond> R = {Rot(10, {0, 0, 1}), Rot(-25, {1, 1, 0}), Rot(40, {0.3, -1, 0.2}),
                                               Rot(5, {1, 0, 0})};
    for (int k = 0; k < 4; ++k) {
      gt.push_back(Pose(0.5 * k, c + g[k], R[k]));
      if (k < 3) gt.push_back(Pose(0.5 * k + 0.25, Eigen::Vector3d(9, 9, 9)));
      est.push_back(Pose(0.5 * k + 0.004, c + 1.1 * g[k], R[k]));
    }
  }
};

TEST(TrajectoryMetrics, HandComputedAteAndRpe) {
  const Example ex;
  const TrajectoryEvaluation ev = EvaluateTrajectory(ex.est, ex.gt);
  EXPECT_EQ(ev.num_estimate, 4);
  EXPECT_EQ(ev.num_ground_truth, 7);
  EXPECT_EQ(ev.num_associated, 4);
  const AteResult& a = ev.ate;
  EXPECT_EQ(a.alignment_status, "ok");
  EXPECT_LT(a.gt_from_estimate.AngleRad(), 1e-9);
  EXPECT_LT(a.gt_from_estimate.translation.norm(), 1e-9);
  EXPECT_NEAR(a.trans_m.rmse, 0.141421356, 1e-8);
  EXPECT_NEAR(a.trans_m.mean, 0.135355339, 1e-8);
  EXPECT_NEAR(a.trans_m.median, 0.120710678, 1e-8);
  EXPECT_NEAR(a.trans_m.std, 0.040974775, 1e-8);
  EXPECT_NEAR(a.trans_m.min, 0.1, 1e-9);
  EXPECT_NEAR(a.trans_m.max, 0.2, 1e-9);
  EXPECT_EQ(a.worst, 2u);
  EXPECT_NEAR(a.rot_deg.max, 0.0, 1e-6);
  EXPECT_EQ(a.ground_truth_index, (std::vector<size_t>{0, 2, 4, 6}));

  const RpeResult& f = ev.rpe_frames;
  EXPECT_EQ(f.num_pairs, 3);
  EXPECT_NEAR(f.trans_m.rmse, 0.238047614, 1e-8);
  EXPECT_NEAR(f.trans_m.mean, 0.227085307, 1e-8);
  EXPECT_NEAR(f.trans_m.median, 0.223606798, 1e-8);
  EXPECT_NEAR(f.trans_m.max, 0.316227766, 1e-8);
  EXPECT_NEAR(f.rot_deg.max, 0.0, 1e-6);
  EXPECT_EQ(f.worst.estimate_index_0, 2u);
  EXPECT_EQ(f.worst.estimate_index_1, 3u);
  EXPECT_DOUBLE_EQ(f.worst.stamp_est_0_s, 1.004);
  EXPECT_DOUBLE_EQ(f.worst.stamp_gt_1_s, 1.5);

  const RpeResult& s = ev.rpe_seconds;
  EXPECT_EQ(s.num_pairs, 2);
  EXPECT_NEAR(s.trans_m.rmse, 0.264575131, 1e-8);
  EXPECT_NEAR(s.trans_m.mean, 0.261803399, 1e-8);
  EXPECT_NEAR(s.trans_m.max, 0.3, 1e-9);
  EXPECT_EQ(s.worst.estimate_index_0, 0u);
  EXPECT_EQ(s.worst.estimate_index_1, 2u);
}

TEST(TrajectoryMetrics, Sim3AlignmentRemovesTheScale) {
  const Example ex;
  TrajectoryMetricsOptions o;
  o.with_scale = true;
  const TrajectoryEvaluation ev = EvaluateTrajectory(ex.est, ex.gt, o);
  EXPECT_EQ(ev.ate.alignment, "sim3");
  EXPECT_NEAR(ev.ate.scale, 1 / 1.1, 1e-12);
  EXPECT_LT(ev.ate.trans_m.max, 1e-9);
}

TEST(TrajectoryMetrics, InvariantToARigidMotionOfTheEstimate) {
  const Example ex;
  const Rigid3d M(Rot(73, {0.2, 0.9, -0.4}), Eigen::Vector3d(-3, 10, 0.7));
  std::vector<StampedPose> moved = ex.est;
  for (auto& p : moved) p.world_from_cam = M * p.world_from_cam;
  const TrajectoryEvaluation a = EvaluateTrajectory(ex.est, ex.gt), b = EvaluateTrajectory(moved, ex.gt);
  EXPECT_NEAR(a.ate.trans_m.rmse, b.ate.trans_m.rmse, 1e-9);
  EXPECT_NEAR(a.ate.trans_m.max, b.ate.trans_m.max, 1e-9);
  EXPECT_NEAR(a.ate.rot_deg.max, b.ate.rot_deg.max, 1e-6);
  EXPECT_NEAR(a.rpe_frames.trans_m.rmse, b.rpe_frames.trans_m.rmse, 1e-9);
  EXPECT_NEAR(a.rpe_seconds.trans_m.rmse, b.rpe_seconds.trans_m.rmse, 1e-9);
  // The alignment found is M^-1.
  EXPECT_LT((b.ate.gt_from_estimate * M).AngleRad(), 1e-9);
  EXPECT_LT((b.ate.gt_from_estimate * M).translation.norm(), 1e-9);
}

TEST(TrajectoryMetrics, RpeUsesTheTumErrorForm) {
  // est pose 1 rotated by 10 deg about z at the same position: A = (Rz10, (1,0,0)), B = (I, (1,0,0)),
  // error = A B^-1 has translation (1,0,0) - Rz10 (1,0,0), |.| = 2 sin 5 deg = 0.174311 m, rotation 10 deg
  // (the B^-1 A form would give 0 m).
  const std::vector<StampedPose> gt = {Pose(0, {0, 0, 0}), Pose(1, {1, 0, 0})};
  const std::vector<StampedPose> est = {Pose(0, {0, 0, 0}), Pose(1, {1, 0, 0}, Rot(10, {0, 0, 1}))};
  const RpeResult r = ComputeRpe(est, gt, AssociatePoses(est, gt, 0.02), "frames", 1);
  ASSERT_EQ(r.num_pairs, 1);
  EXPECT_NEAR(r.trans_m.rmse, 2 * std::sin(5 * kDeg), 1e-12);
  EXPECT_NEAR(r.rot_deg.rmse, 10.0, 1e-9);
}

TEST(TrajectoryMetrics, AssociationFollowsTheGreedyRule) {
  auto stamps = [](const std::vector<double>& t) {
    std::vector<StampedPose> v;
    for (double x : t) v.push_back(Pose(x, Eigen::Vector3d::Zero()));
    return v;
  };
  // est 0.100 <-> gt 0.105 (5 ms) is taken first, so est 0.112 gets gt 0.125 (13 ms) although gt
  // 0.105 is nearer to it (7 ms); 0.199 has nothing within 20 ms;
  // est 0.3 and 0.303 compete for gt 0.302: 0.303 is nearer and wins, 0.3 stays unmatched.
  const auto est = stamps({0.112, 0.100, 0.199, 0.300, 0.303});
  const auto gt = stamps({0.125, 0.105, 0.220, 0.302});
  const auto a = AssociatePoses(est, gt, 0.02);
  const std::vector<std::pair<size_t, size_t>> expected = {{1, 1}, {0, 0}, {4, 3}};  // ordered by estimate stamp
  EXPECT_EQ(a, expected);
  // Strict |dt| < max_dt, as associate.py (values exact in binary).
  EXPECT_TRUE(AssociatePoses(stamps({0.5}), stamps({0.75}), 0.25).empty());
  EXPECT_EQ(AssociatePoses(stamps({0.5}), stamps({0.75}), 0.2500001).size(), 1u);
  // An offset shifts the ground truth.
  const auto b = AssociatePoses(stamps({1.0}), stamps({0.5}), 0.02, 0.5);
  EXPECT_EQ(b, (std::vector<std::pair<size_t, size_t>>{{0, 0}}));
}

TEST(TrajectoryMetrics, DegenerateAndTooFewPoses) {
  std::vector<StampedPose> gt, est;
  for (int k = 0; k < 5; ++k) {
    gt.push_back(Pose(k, {0.5 * k, 0, 0}));
    est.push_back(Pose(k, {0.5 * k + 0.1, 0.2, 0}));  // constant offset along a straight line
  }
  const TrajectoryEvaluation ev = EvaluateTrajectory(est, gt);
  EXPECT_EQ(ev.ate.alignment_status, "degenerate_rotation_from_orientations");
  EXPECT_LT(ev.ate.trans_m.max, 1e-12);
  // A straight trail expressed in a world rotated 30 deg about an axis off the line: positions
  // alone cannot recover the rotation about the line, the orientations do; an exact estimate
  // scores 0 (translation-only alignment would leave centimetres to metres).
  const Rigid3d w(Eigen::Quaterniond(Eigen::AngleAxisd(0.5236, Eigen::Vector3d(0.3, 0.5, 0.8).normalized())),
                  Eigen::Vector3d(1, -2, 0.5));
  std::vector<StampedPose> gt2, est2;
  for (int k = 0; k < 6; ++k) {
    StampedPose g;
    g.timestamp_s = k;
    g.world_from_cam = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.05 * k, Eigen::Vector3d::UnitY())),
                               Eigen::Vector3d(0.1 * k, 0, 0));
    gt2.push_back(g);
    StampedPose e = g;
    e.world_from_cam = w * g.world_from_cam;
    est2.push_back(e);
  }
  const TrajectoryEvaluation ev2 = EvaluateTrajectory(est2, gt2);
  EXPECT_EQ(ev2.ate.alignment_status, "degenerate_rotation_from_orientations");
  EXPECT_LT(ev2.ate.trans_m.max, 1e-9);
  EXPECT_LT(ev2.ate.rot_deg.max, 1e-6);
  const std::vector<StampedPose> two(est.begin(), est.begin() + 2);
  EXPECT_THROW(EvaluateTrajectory(two, gt), InputError);
  TrajectoryMetricsOptions o;
  o.max_dt_s = 0;
  try {
    EvaluateTrajectory(est, gt, o);
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "eval.max_dt_s");
  }
}

TEST(TrajectoryMetrics, JsonAndTextHaveTheExpectedContent) {
  const Example ex;
  const TrajectoryEvaluation ev = EvaluateTrajectory(ex.est, ex.gt);
  const nlohmann::json j = nlohmann::json::parse(TrajectoryEvaluationToJson(ev));
  for (const char* k :
       {"num_estimate", "num_ground_truth", "num_associated", "max_dt_s", "ate", "rpe_frames", "rpe_seconds"})
    EXPECT_TRUE(j.contains(k)) << k;
  for (const char* k : {"alignment", "alignment_status", "scale", "trans_m", "rot_deg", "worst"})
    EXPECT_TRUE(j["ate"].contains(k)) << k;
  for (const char* k : {"count", "rmse", "mean", "median", "std", "min", "max"})
    EXPECT_TRUE(j["ate"]["trans_m"].contains(k)) << k;
  for (const char* k : {"delta", "delta_unit", "num_pairs", "trans_m", "rot_deg", "worst"})
    EXPECT_TRUE(j["rpe_seconds"].contains(k)) << k;
  for (const char* k : {"estimate_index_0", "estimate_index_1", "stamp_est_0_s", "stamp_est_1_s", "stamp_gt_0_s",
                        "stamp_gt_1_s", "trans_error_m", "rot_error_deg"})
    EXPECT_TRUE(j["rpe_frames"]["worst"].contains(k)) << k;
  EXPECT_NEAR(j["ate"]["trans_m"]["rmse"].get<double>(), 0.141421356, 1e-8);
  EXPECT_EQ(j["ate"]["worst"]["estimate_index"].get<int>(), 2);
  EXPECT_EQ(j["rpe_seconds"]["delta_unit"].get<std::string>(), "s");
  EXPECT_EQ(j["rpe_frames"]["num_pairs"].get<int>(), 3);
  EXPECT_DOUBLE_EQ(j["rpe_frames"]["worst"]["stamp_est_0_s"].get<double>(), 1.004);
  const std::string text = TrajectoryEvaluationToText(ev);
  const size_t row = text.find("ATE trans [m] ");
  ASSERT_NE(row, std::string::npos) << text;
  EXPECT_EQ(text.find("4    0.14142    0.13536    0.12071    0.04097    0.10000    0.20000\n", row), row + 28) << text;
  EXPECT_NE(text.find("RPE 1 s trans [m]"), std::string::npos) << text;
  // An RPE interval longer than the trajectory has no pairs: its figures are null / "-", not 0.
  TrajectoryMetricsOptions long_delta;
  long_delta.rpe_delta_s = 100;
  const TrajectoryEvaluation none = EvaluateTrajectory(ex.est, ex.gt, long_delta);
  const nlohmann::json n = nlohmann::json::parse(TrajectoryEvaluationToJson(none));
  EXPECT_EQ(n["rpe_seconds"]["num_pairs"].get<int>(), 0);
  EXPECT_EQ(n["rpe_seconds"]["trans_m"]["count"].get<int>(), 0);
  EXPECT_TRUE(n["rpe_seconds"]["trans_m"]["rmse"].is_null());
  EXPECT_TRUE(n["rpe_seconds"]["rot_deg"]["max"].is_null());
  EXPECT_FALSE(n["rpe_frames"]["trans_m"]["rmse"].is_null());
  const std::string none_text = TrajectoryEvaluationToText(none);
  EXPECT_NE(none_text.find("RPE 100 s trans [m]         0          -          -"), std::string::npos) << none_text;
}

TEST(TrajectoryMetrics, ErrorStatsMatchNumpy) {
  // numpy: median([3, 1, 2]) = 2, std([1, 2, 3, 4]) = 1.118034 (ddof 0).
  EXPECT_DOUBLE_EQ(ComputeErrorStats({3, 1, 2}).median, 2.0);
  const ErrorStats s = ComputeErrorStats({1, 2, 3, 4});
  EXPECT_NEAR(s.std, 1.118033989, 1e-9);
  EXPECT_DOUBLE_EQ(s.median, 2.5);
  EXPECT_NEAR(s.rmse, std::sqrt(7.5), 1e-12);
  EXPECT_EQ(ComputeErrorStats({}).count, 0);
}

TEST(EvalNearestStamp, NearestWithinTheToleranceTiesToTheEarlier) {
  const std::vector<double> t = {1.0, 2.0, 3.0, 3.5};
  EXPECT_EQ(NearestStamp(t, 2.1, 0.2), std::optional<size_t>(1));
  EXPECT_EQ(NearestStamp(t, 2.9, 0.2), std::optional<size_t>(2));
  EXPECT_EQ(NearestStamp(t, 0.95, 0.1), std::optional<size_t>(0));  // before the first
  EXPECT_EQ(NearestStamp(t, 3.55, 0.1), std::optional<size_t>(3));  // after the last
  EXPECT_EQ(NearestStamp(t, 2.0, 0.0), std::optional<size_t>(1));   // exact, zero tolerance
  // The tolerance is honoured: the nearest stamp is 0.3 s away.
  EXPECT_FALSE(NearestStamp(t, 2.3, 0.2));
  EXPECT_EQ(NearestStamp(t, 2.3, 0.3 + 1e-12), std::optional<size_t>(1));
  EXPECT_FALSE(NearestStamp(t, 10.0, 1.0));
  // Midway between two stamps: the earlier one.
  EXPECT_EQ(NearestStamp(t, 3.25, 1.0), std::optional<size_t>(2));
  EXPECT_EQ(NearestStamp(t, 1.5, 1.0), std::optional<size_t>(0));
  EXPECT_FALSE(NearestStamp({}, 1.0, 100.0));
}

}  // namespace
}  // namespace recon
