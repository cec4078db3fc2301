// The slam6d scenarios of seed 001 (Avdiu) on synthetic sparse feature-point images (~300 points,
// 1 cm noise, exact ground truth; tests/support/feature_points.h): (a) stationary sensor, (b) known
// motion, (c) a trail of consecutive images, (d) a loop returning to its first images. Each
// registered by pairwise ICP and by metascan ICP (optim/scan_registration.h), each without and with
// global relaxation. Prints a Markdown table: ATE RMSE (SE(3)-aligned, eval/trajectory_metrics.h),
// the final pose's drift (first image = world, no alignment), and the worst position error,
// averaged over the seeds.
//   build/bench/optim_slam6d_scenarios [seeds=5]
#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>

#include "pipeline/eval/trajectory_metrics.h"
#include "pipeline/optim/scan_registration.h"
#include "tests/support/feature_points.h"

namespace recon {
namespace {

constexpr double kDeg = M_PI / 180.0;

struct Scenario {
  std::string name;
  std::vector<Rigid3d> truth;     // first = identity
  std::vector<Rigid3d> odometry;  // empty: no odometry (global registration gives the guess)
  std::vector<RegistrationCloud> scans;
};

// Odometry: the true steps each multiplied by a random error (5 cm, 1 cm vertical, 2 deg of yaw).
std::vector<Rigid3d> NoisyOdometry(const std::vector<Rigid3d>& truth, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0, 1);
  std::vector<Rigid3d> out{Rigid3d()};
  for (size_t k = 1; k < truth.size(); ++k) {
    const Rigid3d err(Eigen::Quaterniond(Eigen::AngleAxisd(2.0 * kDeg * n(rng), Eigen::Vector3d::UnitZ())),
                      Eigen::Vector3d(0.05 * n(rng), 0.05 * n(rng), 0.01 * n(rng)));
    out.push_back(out.back() * (truth[k - 1].Inverse() * truth[k]) * err);
  }
  return out;
}

Scenario Make(const std::string& name, const testing::FeatureWorldOptions& w, const std::vector<Rigid3d>& path,
              double range_m, bool odometry, uint64_t seed) {
  const std::vector<Eigen::Vector3d> world = testing::MakeFeatureWorld(w);
  Scenario s;
  s.name = name;
  testing::FeatureViewOptions v;
  v.max_range_m = range_m;
  v.noise_sigma_m = 0.01;
  for (size_t k = 0; k < path.size(); ++k) {
    v.seed = seed * 1000 + k;
    s.scans.push_back(RegistrationCloud{testing::ViewFeatureWorld(world, path[k], v), {}});
    s.truth.push_back(path[0].Inverse() * path[k]);
  }
  if (odometry) s.odometry = NoisyOdometry(s.truth, seed + 7);
  return s;
}

std::vector<Scenario> Scenarios(uint64_t seed) {
  std::vector<Scenario> out;
  testing::FeatureWorldOptions w;
  w.seed = seed;
  // (a) stationary: 10 images from one pose (independent subsamples and noise), no odometry.
  w.length_m = 3.0;
  out.push_back(Make("a stationary", w, std::vector<Rigid3d>(10, testing::PathPoses(w, 2, 1.5)[1]), 10.0, false, seed));
  // (b) known motion: 6 images, each 0.3 m further and turned 15 deg, registered without a guess.
  std::vector<Rigid3d> b;
  for (int k = 0; k < 6; ++k)
    b.emplace_back(Eigen::Quaterniond(Eigen::AngleAxisd(15.0 * kDeg * k, Eigen::Vector3d::UnitZ())),
                   Eigen::Vector3d(0.8 + 0.3 * k, 0, 0.5));
  out.push_back(Make("b known motion", w, b, 10.0, false, seed));
  // (c) trail: 20 images 0.5 m apart along a 12 m strip, 3 m range, noisy odometry.
  w.length_m = 12.0;
  out.push_back(Make("c trail", w, testing::PathPoses(w, 20, 0.5), 3.0, true, seed));
  // (d) loop: 16 images round a ring of 5 m radius (1.96 m apart), 3.5 m range, noisy odometry.
  w.ring = true;
  w.ring_radius_m = 5.0;
  out.push_back(Make("d loop", w, testing::PathPoses(w, 16, 2 * M_PI * 5.0 / 16), 3.5, true, seed));
  return out;
}

ScanSequenceOptions Options(ScanSequenceMode mode, bool relax, bool global) {
  ScanSequenceOptions o;
  o.mode = mode;
  o.relax = relax;
  o.icp.method = IcpMethod::kPointToPoint;
  o.icp.max_correspondence_distance_m = 0.1;
  o.relaxation.icp = o.icp;
  o.relaxation.min_overlap = 0.2;
  o.global_initial = global;
  o.global.icp = o.icp;
  o.global.icp.max_correspondence_distance_m = 0.05;
  return o;
}

struct Row {
  double ate_cm = 0, drift_cm = 0, drift_deg = 0, worst_cm = 0, seconds = 0;
  int edges = 0, rounds = 0;
};

}  // namespace
}  // namespace recon

int main(int argc, char** argv) {
  using namespace recon;
  const int seeds = argc > 1 ? std::atoi(argv[1]) : 5;
  std::vector<std::string> names;
  std::vector<std::array<Row, 4>> rows;  // pairwise, pairwise+relax, metascan, metascan+relax
  std::vector<double> odo_ate;
  for (int seed = 1; seed <= seeds; ++seed) {
    const std::vector<Scenario> sc = Scenarios(uint64_t(seed));
    if (rows.empty()) {
      rows.resize(sc.size());
      odo_ate.assign(sc.size(), 0.0);
      for (const Scenario& s : sc) names.push_back(s.name);
    }
    for (size_t i = 0; i < sc.size(); ++i) {
      const Scenario& s = sc[i];
      std::vector<StampedPose> gt;
      for (size_t k = 0; k < s.truth.size(); ++k) gt.push_back({double(k), s.truth[k]});
      std::vector<std::pair<size_t, size_t>> assoc;
      for (size_t k = 0; k < s.truth.size(); ++k) assoc.push_back({k, k});
      // A stationary trajectory has no extent to align: its ATE is taken unaligned (first = world).
      const bool align = s.name[0] != 'a';
      auto ate_cm = [&](const std::vector<Rigid3d>& est) {
        double sum = 0;
        if (!align) {
          for (size_t k = 0; k < est.size(); ++k) sum += (est[k].translation - s.truth[k].translation).squaredNorm();
          return 100 * std::sqrt(sum / est.size());
        }
        std::vector<StampedPose> e;
        for (size_t k = 0; k < est.size(); ++k) e.push_back({double(k), est[k]});
        return 100 * ComputeAte(e, gt, assoc).trans_m.rmse;
      };
      if (!s.odometry.empty()) odo_ate[i] += ate_cm(s.odometry) / seeds;
      int c = 0;
      for (ScanSequenceMode mode : {ScanSequenceMode::kPairwise, ScanSequenceMode::kMetascan})
        for (bool relax : {false, true}) {
          const auto t0 = std::chrono::steady_clock::now();
          const ScanSequenceResult r =
              RegisterScanSequence(s.scans, s.odometry, Options(mode, relax, s.odometry.empty()));
          Row& row = rows[i][c++];
          row.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / seeds;
          const std::vector<Rigid3d>& est = r.world_from_scan;
          row.ate_cm += ate_cm(est) / seeds;
          const Rigid3d d = s.truth.back().Inverse() * est.back();
          row.drift_cm += 100 * d.translation.norm() / seeds;
          row.drift_deg += d.AngleRad() / kDeg / seeds;
          double worst = 0;
          for (size_t k = 0; k < est.size(); ++k)
            worst = std::max(worst, (est[k].translation - s.truth[k].translation).norm());
          row.worst_cm += 100 * worst / seeds;
          row.edges += int(r.relaxation.edges.size());
          row.rounds += r.relaxation.rounds;
        }
    }
  }
  std::printf(
      "| scenario | images | odometry ATE (cm) | method | relaxation | ATE (cm) | final drift (cm / deg) | worst "
      "position error (cm) | edges / rounds (sum over seeds) | s per run |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
  const char* method[4] = {"pairwise", "pairwise", "metascan", "metascan"};
  const char* relax[4] = {"no", "yes", "no", "yes"};
  for (size_t i = 0; i < rows.size(); ++i)
    for (int c = 0; c < 4; ++c) {
      const Row& r = rows[i][c];
      const std::string odo = odo_ate[i] > 0 ? std::to_string(odo_ate[i]).substr(0, 5) : "none";
      std::printf("| %s | %zu | %s | %s | %s | %.2f | %.2f / %.3f | %.2f | %d / %d | %.3f |\n", names[i].c_str(),
                  Scenarios(1)[i].scans.size(), odo.c_str(), method[c], relax[c], r.ate_cm, r.drift_cm, r.drift_deg,
                  r.worst_cm, r.edges, r.rounds, r.seconds);
    }
  // Global registration of one sparse image against a moved copy (independent subsample and noise)
  // without an initial guess: success rate (within 1 cm / 0.5 deg) against the rotation angle.
  std::printf(
      "\n| rotation (deg, axis (0.2, -0.3, 1)) | global + ICP: within 1 cm / 0.5 deg | median error (cm / deg) | mean "
      "s |\n");
  std::printf("|---|---|---|---|\n");
  for (double angle : {0.0, 28.0, 60.0, 90.0, 134.0, 180.0}) {
    int ok = 0;
    std::vector<double> et, er;
    double secs = 0;
    const int trials = 4 * seeds;
    for (int t = 0; t < trials; ++t) {
      testing::FeatureWorldOptions w;
      w.length_m = 2.5;
      w.width_m = 2.5;
      w.seed = 500 + t;
      const std::vector<Eigen::Vector3d> world = testing::MakeFeatureWorld(w);
      testing::FeatureViewOptions v;
      v.max_range_m = 10.0;
      v.noise_sigma_m = 0.01;
      const Rigid3d sensor(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1.25, 0, 0.5));
      const Rigid3d truth(
          Eigen::Quaterniond(Eigen::AngleAxisd(angle * kDeg, Eigen::Vector3d(0.2, -0.3, 1).normalized())),
          Eigen::Vector3d(0.4, -0.3, 0.1));
      v.seed = 2 * t + 1;
      const RegistrationCloud a{testing::ViewFeatureWorld(world, sensor, v), {}};
      v.seed = 2 * t + 2;
      const RegistrationCloud b =
          TransformCloud(RegistrationCloud{testing::ViewFeatureWorld(world, sensor, v), {}}, truth);
      const auto t0 = std::chrono::steady_clock::now();
      const GlobalRegistrationResult r = RegisterGlobal(a, b, Options(ScanSequenceMode::kPairwise, false, true).global);
      secs += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / trials;
      const double dt = 100 * (r.target_from_source.translation - truth.translation).norm();
      const double dr = (r.target_from_source.Inverse() * truth).AngleRad() / kDeg;
      ok += dt <= 1.0 && dr <= 0.5;
      et.push_back(dt);
      er.push_back(dr);
    }
    std::nth_element(et.begin(), et.begin() + et.size() / 2, et.end());
    std::nth_element(er.begin(), er.begin() + er.size() / 2, er.end());
    std::printf("| %.0f | %d / %d | %.2f / %.3f | %.3f |\n", angle, ok, trials, et[et.size() / 2], er[er.size() / 2],
                secs);
  }
  return 0;
}
