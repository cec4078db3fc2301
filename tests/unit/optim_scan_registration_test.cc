#include "pipeline/optim/scan_registration.h"

#include <gtest/gtest.h>

#include <omp.h>

#include <random>

#include "pipeline/core/error.h"
#include "pipeline/registration/scan_pair.h"
#include "tests/support/feature_points.h"

namespace recon {
namespace {

constexpr double kDeg = M_PI / 180.0;

// A loop of sparse feature-point images (seed 001 scenario d): a ring of objects, the sensor going
// once round it and seeing its first images again at the end.
struct Loop {
  std::vector<Rigid3d> truth;     // world_from_scan, first = identity
  std::vector<Rigid3d> odometry;  // truth with a random error per step (accumulating)
  std::vector<RegistrationCloud> scans;
};

Loop MakeLoop(int count, uint64_t seed) {
  testing::FeatureWorldOptions w;
  w.ring = true;
  w.ring_radius_m = 5.0;
  w.seed = seed;
  const std::vector<Eigen::Vector3d> world = testing::MakeFeatureWorld(w);
  const std::vector<Rigid3d> path = testing::PathPoses(w, count, 2 * M_PI * w.ring_radius_m / count);
  Loop l;
  testing::FeatureViewOptions v;
  v.max_range_m = 3.5;
  v.noise_sigma_m = 0.01;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0, 1);
  Rigid3d odo;
  for (int k = 0; k < count; ++k) {
    v.seed = seed * 1000 + k;
    l.scans.push_back(RegistrationCloud{testing::ViewFeatureWorld(world, path[k], v), {}});
    l.truth.push_back(path[0].Inverse() * path[k]);
    if (k > 0) {
      const Rigid3d step = l.truth[k - 1].Inverse() * l.truth[k];
      const Rigid3d err(Eigen::Quaterniond(Eigen::AngleAxisd(2.0 * kDeg * n(rng), Eigen::Vector3d::UnitZ())),
                        Eigen::Vector3d(0.05 * n(rng), 0.05 * n(rng), 0.01 * n(rng)));
      odo = odo * step * err;
    }
    l.odometry.push_back(odo);
  }
  return l;
}

double MaxPositionErrorM(const std::vector<Rigid3d>& est, const std::vector<Rigid3d>& truth) {
  double e = 0;
  for (size_t k = 0; k < est.size(); ++k) e = std::max(e, (est[k].translation - truth[k].translation).norm());
  return e;
}

ScanSequenceOptions SparseOptions(ScanSequenceMode mode, bool relax) {
  ScanSequenceOptions o;
  o.mode = mode;
  o.relax = relax;
  o.icp.method = IcpMethod::kPointToPoint;
  o.icp.max_correspondence_distance_m = 0.1;
  o.relaxation.icp = o.icp;
  o.relaxation.min_overlap = 0.2;
  return o;
}

TEST(ScanRegistration, RelaxationReducesTheLoopErrorOfPairwiseAndMetascan) {
  const Loop l = MakeLoop(16, 21);
  for (const RegistrationCloud& s : l.scans) ASSERT_GE(s.size(), 250u);
  const double odo_err = MaxPositionErrorM(l.odometry, l.truth);
  for (ScanSequenceMode mode : {ScanSequenceMode::kPairwise, ScanSequenceMode::kMetascan}) {
    const ScanSequenceResult seq = RegisterScanSequence(l.scans, l.odometry, SparseOptions(mode, false));
    const ScanSequenceResult rel = RegisterScanSequence(l.scans, l.odometry, SparseOptions(mode, true));
    const double seq_err = MaxPositionErrorM(seq.world_from_scan, l.truth);
    const double rel_err = MaxPositionErrorM(rel.world_from_scan, l.truth);
    SCOPED_TRACE(ScanSequenceModeChoices().NameOf(mode));
    EXPECT_EQ(seq.world_from_scan.size(), l.scans.size());
    EXPECT_EQ(seq.world_from_scan[0].ToMatrix(), Eigen::Matrix4d::Identity());
    EXPECT_EQ(rel.world_from_scan[0].ToMatrix(), Eigen::Matrix4d::Identity());
    EXPECT_TRUE(rel.relaxation.converged) << rel.relaxation.rounds << " rounds";
    // The loop closes: the last scan has an edge to the first.
    bool closes = false;
    for (const FramePair& p : rel.relaxation.edges) closes = closes || (p.i == 0 && p.j + 1 == l.scans.size());
    EXPECT_TRUE(closes);
    EXPECT_LT(rel_err, 0.6 * seq_err) << "odometry " << odo_err << " sequential " << seq_err << " relaxed " << rel_err;
    EXPECT_LT(rel_err, 0.05);
    std::printf("%s: odometry %.4f m, sequential %.4f m, relaxed %.4f m (%d rounds, %zu edges)\n",
                ScanSequenceModeChoices().NameOf(mode).c_str(), odo_err, seq_err, rel_err, rel.relaxation.rounds,
                rel.relaxation.edges.size());
  }
}

// Each scan tries its max_neighbours nearest scans only: on a loop whose scans overlap several
// others, a budget of 3 bounds the registered pairs by 3 n (all pairs: n (n - 1) / 2), and the
// relaxation still closes the loop about as well as with every pair.
TEST(ScanRegistration, RelaxationBoundsItsPairsByANeighbourBudget) {
  const Loop l = MakeLoop(16, 21);
  const int n = int(l.scans.size());
  ScanSequenceOptions o = SparseOptions(ScanSequenceMode::kPairwise, true);
  o.relaxation.max_neighbours = 0;
  const ScanSequenceResult all = RegisterScanSequence(l.scans, l.odometry, o);
  o.relaxation.max_neighbours = 3;
  const ScanSequenceResult bounded = RegisterScanSequence(l.scans, l.odometry, o);
  const ScanRelaxationResult& a = all.relaxation;
  const ScanRelaxationResult& b = bounded.relaxation;
  EXPECT_LE(b.pairs_tried, 3 * n);
  EXPECT_LT(b.pairs_tried, a.pairs_tried);
  EXPECT_LE(int64_t(b.edges.size()), b.pairs_tried);
  EXPECT_LT(b.icp_runs, a.icp_runs);
  EXPECT_TRUE(b.converged) << b.rounds << " rounds";
  bool closes = false;
  for (const FramePair& p : b.edges) closes = closes || (p.i == 0 && int(p.j) + 1 == n);
  EXPECT_TRUE(closes);
  const double err_all = MaxPositionErrorM(all.world_from_scan, l.truth);
  const double err_bounded = MaxPositionErrorM(bounded.world_from_scan, l.truth);
  EXPECT_LT(err_bounded, 0.05);
  EXPECT_LT(err_bounded, 1.5 * err_all + 0.005) << "all pairs " << err_all;
  std::printf(
      "all pairs: %lld tried, %zu edges, %lld ICP runs, %.4f m; budget 3: %lld tried, %zu edges, %lld runs, %.4f m\n",
      (long long)a.pairs_tried, a.edges.size(), (long long)a.icp_runs, err_all, (long long)b.pairs_tried,
      b.edges.size(), (long long)b.icp_runs, err_bounded);
}

TEST(ScanRegistration, SequenceWithoutOdometryUsesGlobalRegistration) {
  // Three images, 1 m and 40 degrees apart: no usable guess without odometry.
  testing::FeatureWorldOptions w;
  w.length_m = 4.0;
  w.seed = 31;
  const std::vector<Eigen::Vector3d> world = testing::MakeFeatureWorld(w);
  std::vector<Rigid3d> truth;
  std::vector<RegistrationCloud> scans;
  testing::FeatureViewOptions v;
  v.max_range_m = 10.0;
  for (int k = 0; k < 3; ++k) {
    truth.emplace_back(Eigen::Quaterniond(Eigen::AngleAxisd(40.0 * kDeg * k, Eigen::Vector3d::UnitZ())),
                       Eigen::Vector3d(1.5 + 0.5 * k, 0, 0.5));
    v.seed = 100 + k;
    scans.push_back(RegistrationCloud{testing::ViewFeatureWorld(world, truth[k], v), {}});
  }
  ScanSequenceOptions o = SparseOptions(ScanSequenceMode::kMetascan, true);
  o.icp.max_correspondence_distance_m = 0.05;
  o.global_initial = true;
  o.global.icp = o.icp;
  const ScanSequenceResult r = RegisterScanSequence(scans, {}, o);
  ASSERT_EQ(r.world_from_scan.size(), 3u);
  for (int k = 1; k < 3; ++k) {
    const Rigid3d t = truth[0].Inverse() * truth[k];
    EXPECT_EQ(r.initial_guess[k], "global");
    EXPECT_LT((r.world_from_scan[k].translation - t.translation).norm(), 0.01) << k;
    EXPECT_LT((r.world_from_scan[k].Inverse() * t).AngleRad() / kDeg, 0.3) << k;
  }
}

TEST(ScanRegistration, CheckNamesKeysAndSizes) {
  ScanRelaxationOptions o;
  o.min_overlap = 0;
  try {
    o.Check();
    FAIL() << "no ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("relaxation.min_overlap"), std::string::npos) << e.what();
  }
  EXPECT_THROW(RelaxScans({RegistrationCloud(), RegistrationCloud()}, {Rigid3d()}, ScanRelaxationOptions()),
               InputError);
}

TEST(ScanRegistration, RelaxationIsTheSameWithOneAndTwoThreads) {
  const Loop l = MakeLoop(8, 22);
  const ScanSequenceOptions o = SparseOptions(ScanSequenceMode::kPairwise, true);
  omp_set_num_threads(1);
  const ScanSequenceResult r1 = RegisterScanSequence(l.scans, l.odometry, o);
  omp_set_num_threads(2);
  const ScanSequenceResult r2 = RegisterScanSequence(l.scans, l.odometry, o);
  ASSERT_EQ(r1.world_from_scan.size(), r2.world_from_scan.size());
  for (size_t k = 0; k < r1.world_from_scan.size(); ++k)
    EXPECT_EQ(r1.world_from_scan[k].ToMatrix(), r2.world_from_scan[k].ToMatrix()) << k;
}

// A wide scan and a later, narrow one inside it (a sensor that sees far, then one close to an
// object): only a small share of the first scan lies near the second, so its one-way fitness is below
// min_overlap, while nearly all of the second is explained by the first. The pair must be an edge.
TEST(ScanRegistration, RelaxationScoresAPairOfUnequalCoverageBothWays) {
  testing::FeatureWorldOptions w;
  w.length_m = 8.0;
  w.seed = 31;
  const std::vector<Eigen::Vector3d> world = testing::MakeFeatureWorld(w);
  const std::vector<Rigid3d> path = testing::PathPoses(w, 2, 2.0, 0.5);
  testing::FeatureViewOptions wide, narrow;
  wide.max_range_m = 9.0;
  wide.max_points = 100000;
  wide.seed = 1;
  narrow.max_range_m = 1.2;
  narrow.max_points = 100000;
  narrow.seed = 2;
  const std::vector<RegistrationCloud> scans = {{testing::ViewFeatureWorld(world, path[0], wide), {}},
                                                {testing::ViewFeatureWorld(world, path[1], narrow), {}}};
  const Rigid3d truth = path[0].Inverse() * path[1];  // world_from_scan 1
  const Rigid3d error(Eigen::Quaterniond(Eigen::AngleAxisd(1.0 * kDeg, Eigen::Vector3d::UnitZ())),
                      Eigen::Vector3d(0.03, -0.02, 0.01));
  ScanRelaxationOptions o = SparseOptions(ScanSequenceMode::kPairwise, true).relaxation;
  o.min_overlap = 0.3;
  const ScanPairResult s = ScoreScanPair(scans[0], scans[1], truth.Inverse(), o.icp, IcpResult());
  ASSERT_LT(s.fitness_ab, o.min_overlap);  // the one-way score alone would drop the pair
  ASSERT_GT(s.fitness_ba, 0.9);
  const ScanRelaxationResult r = RelaxScans(scans, {Rigid3d(), truth * error}, o);
  ASSERT_EQ(r.edges.size(), 1u);
  EXPECT_TRUE(r.converged);
  EXPECT_LT((r.world_from_scan[1].translation - truth.translation).norm(), 0.005);
  EXPECT_LT((r.world_from_scan[1].Inverse() * truth).AngleRad() / kDeg, 0.2);
}

TEST(ScanRegistration, OptionsRoundTripThroughYaml) {
  ScanSequenceOptions o;
  o.mode = ScanSequenceMode::kPairwise;
  o.global_initial = true;
  o.global.normal_viewpoint = NormalViewpoint::kOrigin;
  o.global.feature_radius_m = 1.5;
  o.relaxation.min_overlap = 0.4;
  const std::string yaml = OptionsToYaml(o);
  ScanSequenceOptions back;
  ReadOptions(YAML::Load(yaml), "scan_sequence", "test.yaml", &back);
  EXPECT_EQ(OptionsToYaml(back), yaml);
  EXPECT_EQ(back.mode, ScanSequenceMode::kPairwise);
  EXPECT_EQ(back.global.normal_viewpoint, NormalViewpoint::kOrigin);
  EXPECT_DOUBLE_EQ(back.global.feature_radius_m, 1.5);
  EXPECT_DOUBLE_EQ(back.relaxation.min_overlap, 0.4);
  EXPECT_FALSE(ListOptions("scan_sequence", o).empty());
}

}  // namespace
}  // namespace recon
