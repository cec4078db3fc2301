// Scan registration on the real laser scans of ../shared/data (Markdown tables on stdout):
//  1. 3DTK / slam6d corridor (3 scans): our scan-to-scan transforms (pairwise ICP from the odometry
//     .pose, from the identity, and global registration + ICP from nothing; metascan + relaxation)
//     against slam6d's own .frames result (a reference, not ground truth).
//  2. Spinning sensors (KITTI .bin, PJLab .pcd): no consecutive real scans, so each scan is
//     registered against a transformed, independently subsampled and noised copy of itself (the
//     transform is the truth); from the identity as the only guess, for a small motion and for the
//     copy turned far about the vertical axis. Wall time against PCL GICP alone at full resolution.
//  3. Basin: success rate against the initial yaw offset (0-180 deg), ours (global + ICP) and
//     plain point-to-plane ICP.
//   build/bench/optim_laser_scans [section=all|3dtk|spinning|basin]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>

#include "pipeline/optim/scan_registration.h"
#include "pipeline/sources/laser_scan.h"

#ifndef RECON_SHARED_DATA
#define RECON_SHARED_DATA "../shared/data"
#endif

namespace recon {
namespace {

constexpr double kDeg = M_PI / 180.0;
using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

bool Exists(const std::string& p) {
  std::FILE* f = std::fopen(p.c_str(), "rb");
  if (f) std::fclose(f);
  return f != nullptr;
}

RegistrationCloud ToCloud(const LaserScan& s) {
  RegistrationCloud c;
  for (size_t i = 0; i < s.size(); ++i)
    if (s.valid.empty() || s.valid[i]) c.points.push_back(s.points[i].cast<double>());
  return c;
}

double TransErrCm(const Rigid3d& a, const Rigid3d& b) { return 100 * (a.translation - b.translation).norm(); }
double RotErrDeg(const Rigid3d& a, const Rigid3d& b) { return (a.Inverse() * b).AngleRad() / kDeg; }

std::string Fmt(const Eigen::Vector3d& v) {
  char b[96];
  std::snprintf(b, sizeof b, "(%.3f %.3f %.3f)", v.x(), v.y(), v.z());
  return b;
}

// Point-to-plane ICP from coarse to fine correspondence radii, each stage from the previous result.
IcpResult CoarseToFineIcp(const RegistrationCloud& src, const RegistrationCloud& tgt, const Rigid3d& guess,
                          const std::vector<double>& radii_m, IcpMethod method = IcpMethod::kPointToPlane) {
  IcpOptions o;
  o.method = method;
  o.max_iterations = 50;
  IcpResult r;
  r.target_from_source = guess;
  for (double rad : radii_m) {
    o.max_correspondence_distance_m = rad;
    r = RefineIcp(src, tgt, r.target_from_source, o);
  }
  return r;
}

// --- 1. 3DTK -----------------------------------------------------------------------------------
void Section3dtk() {
  const std::string dir = std::string(RECON_SHARED_DATA) + "/3dtk_slam6d_example_scans";
  if (!Exists(dir + "/scan000.3d")) {
    std::printf("SKIPPED: ../shared/data/3dtk_slam6d_example_scans not found\n");
    return;
  }
  std::vector<RegistrationCloud> full, scans;
  std::vector<Rigid3d> odo, ref;
  for (int k = 0; k < 3; ++k) {
    char base[16];
    std::snprintf(base, sizeof base, "/scan%03d", k);
    const std::string name = dir + base;
    full.push_back(ToCloud(ReadUosScan(std::string(name) + ".3d")));
    scans.push_back(VoxelDownsample(full.back(), 0.05));
    odo.push_back(ReadUosPoseFile(std::string(name) + ".pose"));
    ref.push_back(ReadUosFramesFile(std::string(name) + ".frames"));
  }
  for (int k = 2; k >= 0; --k) {
    odo[k] = odo[0].Inverse() * odo[k];
    ref[k] = ref[0].Inverse() * ref[k];
  }
  std::printf("3DTK scans: %zu / %zu / %zu valid points, %zu / %zu / %zu after a 5 cm voxel grid\n\n", full[0].size(),
              full[1].size(), full[2].size(), scans[0].size(), scans[1].size(), scans[2].size());
  std::printf(
      "| pair | initial guess | method | vs .frames: translation (cm) | rotation (deg) | odometry vs .frames (cm / "
      "deg) | fitness at 5 cm, point-to-plane score | s |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  const std::vector<double> radii = {0.5, 0.2, 0.1, 0.05};
  for (int k = 0; k + 1 < 3; ++k) {
    const Rigid3d ref_rel = ref[k].Inverse() * ref[k + 1];  // k_from_{k+1}
    const Rigid3d odo_rel = odo[k].Inverse() * odo[k + 1];
    char pair[32];
    std::snprintf(pair, sizeof pair, "%d -> %d", k + 1, k);
    const std::string odo_err = std::to_string(TransErrCm(odo_rel, ref_rel)).substr(0, 5) + " / " +
                                std::to_string(RotErrDeg(odo_rel, ref_rel)).substr(0, 5);
    // Our score (5 cm, point-to-plane) of slam6d's transform and of the odometry, for comparison.
    IcpOptions score;
    score.max_correspondence_distance_m = 0.05;
    const IcpResult ref_score = ScoreAlignment(scans[k + 1], scans[k], ref_rel, score);
    std::printf("| %s | - | slam6d .frames (reference) | 0 | 0 | %s | %.3f (RMSE %.2f cm) | - |\n", pair,
                odo_err.c_str(), ref_score.fitness, 100 * ref_score.inlier_rmse_m);
    for (int guess_kind = 0; guess_kind < 4; ++guess_kind) {
      const Clock::time_point t0 = Clock::now();
      Rigid3d guess = guess_kind == 0 || guess_kind == 3 ? odo_rel : Rigid3d();
      const IcpMethod icp_method = guess_kind == 3 ? IcpMethod::kPointToPoint : IcpMethod::kPointToPlane;
      std::string method =
          guess_kind == 3 ? "point-to-point ICP 0.5/0.2/0.1/0.05 m" : "point-to-plane ICP 0.5/0.2/0.1/0.05 m";
      if (guess_kind == 2) {
        GlobalRegistrationOptions g;
        g.voxel_size_m = 0.2;
        g.normal_radius_m = 0.4;
        g.feature_radius_m = 1.0;
        g.normal_viewpoint = NormalViewpoint::kOrigin;
        g.mutual_filter = true;
        g.inlier_distance_m = 0.2;
        g.refine_icp = false;
        const GlobalRegistrationResult gr = RegisterGlobal(scans[k + 1], scans[k], g);
        guess = gr.target_from_source;
        method = "global (FPFH+RANSAC, " + gr.status + ") + " + method;
      }
      const IcpResult r = CoarseToFineIcp(scans[k + 1], scans[k], guess, radii, icp_method);
      const IcpResult r_score = ScoreAlignment(scans[k + 1], scans[k], r.target_from_source, score);
      if (std::getenv("RECON_BENCH_VERBOSE")) {
        auto rv = [](const Rigid3d& T) {
          const Eigen::AngleAxisd aa(T.rotation);
          return Eigen::Vector3d(aa.axis() * aa.angle() / kDeg);
        };
        const Rigid3d& T = r.target_from_source;
        std::fprintf(stderr, "rotvec deg ref %s odo %s ours %s | t ref %s ours %s\n", Fmt(rv(ref_rel)).c_str(),
                     Fmt(rv(odo_rel)).c_str(), Fmt(rv(T)).c_str(), Fmt(ref_rel.translation).c_str(),
                     Fmt(T.translation).c_str());
      }
      std::printf("| %s | %s | %s | %.2f | %.3f | %s | %.3f (RMSE %.2f cm) | %.2f |\n", pair,
                  guess_kind == 0 || guess_kind == 3 ? "odometry .pose" : "none (identity)", method.c_str(),
                  TransErrCm(r.target_from_source, ref_rel), RotErrDeg(r.target_from_source, ref_rel), odo_err.c_str(),
                  r_score.fitness, 100 * r_score.inlier_rmse_m, Since(t0));
    }
  }
  // The sequence: metascan from the odometry, then global relaxation; world poses vs .frames.
  for (bool relax : {false, true}) {
    ScanSequenceOptions o;
    o.mode = ScanSequenceMode::kMetascan;
    o.icp.method = IcpMethod::kPointToPlane;
    o.icp.max_iterations = 50;
    o.icp.max_correspondence_distance_m = 0.1;
    o.icp.cloud.voxel_size_m = 0.05;
    o.relax = relax;
    o.relaxation.icp = o.icp;
    // Start each pair from the coarse-to-fine pairwise result: the sequence's ICP has one radius.
    std::vector<Rigid3d> start{Rigid3d()};
    for (int k = 1; k < 3; ++k)
      start.push_back(
          start.back() *
          CoarseToFineIcp(scans[k], scans[k - 1], odo[k - 1].Inverse() * odo[k], {0.5, 0.2}).target_from_source);
    const Clock::time_point t0 = Clock::now();
    const ScanSequenceResult r = RegisterScanSequence(scans, start, o);
    for (int k = 1; k < 3; ++k)
      std::printf(
          "| world <- %d | odometry .pose, 0.5/0.2 m pairwise | metascan 0.1 m%s | %.2f | %.3f | %s | %.3f | %.2f |\n",
          k, relax ? " + relaxation" : "", TransErrCm(r.world_from_scan[k], ref[k]),
          RotErrDeg(r.world_from_scan[k], ref[k]),
          (std::to_string(TransErrCm(odo[k], ref[k])).substr(0, 5) + " / " +
           std::to_string(RotErrDeg(odo[k], ref[k])).substr(0, 5))
              .c_str(),
          r.sequential_icp[k].fitness, Since(t0));
  }
}

// --- 2./3. spinning sensors --------------------------------------------------------------------
struct SpinPair {
  std::string name;
  RegistrationCloud full_a, full_b;  // independent 50 % subsamples, 1 cm noise; b moved by truth
};

RegistrationCloud Subsample(const RegistrationCloud& c, double keep, double sigma, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> n(0, sigma);
  RegistrationCloud out;
  for (const Eigen::Vector3d& p : c.points)
    if (u(rng) < keep) out.points.push_back(p + Eigen::Vector3d(n(rng), n(rng), n(rng)));
  return out;
}

std::vector<std::pair<std::string, RegistrationCloud>> SpinningScans() {
  std::vector<std::pair<std::string, RegistrationCloud>> out;
  const std::string d = RECON_SHARED_DATA;
  for (const char* f : {"000000", "000001"}) {
    const std::string p = d + "/kitti_object_velodyne_camera/velodyne/" + f + ".bin";
    if (Exists(p)) out.push_back({std::string("KITTI ") + f, ToCloud(ReadKittiBin(p))});
  }
  for (const char* f : {"1", "2"}) {
    const std::string p = d + "/pjlab_lidar_camera_calib/" + f + "/calib.pcd";
    if (Exists(p)) out.push_back({std::string("PJLab ") + f, ToCloud(ReadPclCloud(p))});
  }
  return out;
}

Rigid3d Yawed(double yaw_deg, const Eigen::Vector3d& t) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(yaw_deg * kDeg, Eigen::Vector3d::UnitZ()) *
                                    Eigen::AngleAxisd(0.5 * kDeg, Eigen::Vector3d::UnitX())),
                 t);
}

GlobalRegistrationOptions SpinGlobal() {
  GlobalRegistrationOptions g;
  g.voxel_size_m = 0.5;
  g.normal_radius_m = 1.0;
  g.feature_radius_m = 2.5;
  g.normal_viewpoint = NormalViewpoint::kOrigin;
  g.mutual_filter = true;
  g.inlier_distance_m = 0.5;
  g.refine_icp = false;
  return g;
}

struct Outcome {
  Rigid3d T;
  double seconds = 0;
  std::string status;
};

// Ours: global registration on 0.5 m voxels, then point-to-plane ICP on 0.1 m voxels (0.3 / 0.1 m radii:
// the RANSAC transform is already within its 0.5 m inlier distance).
Outcome Ours(const RegistrationCloud& a, const RegistrationCloud& b) {
  const Clock::time_point t0 = Clock::now();
  const GlobalRegistrationResult g = RegisterGlobal(a, b, SpinGlobal());
  const RegistrationCloud sa = VoxelDownsample(a, 0.1), sb = VoxelDownsample(b, 0.1);
  const IcpResult r = CoarseToFineIcp(sa, sb, g.target_from_source, {0.3, 0.1});
  if (std::getenv("RECON_BENCH_VERBOSE"))
    std::fprintf(stderr,
                 "ours: features %.2f s (%d / %d keypoints, %d matches), RANSAC %.2f s (%d samples), total %.2f s\n",
                 g.feature_seconds, g.num_source_keypoints, g.num_target_keypoints, g.num_correspondences,
                 g.ransac_seconds, g.ransac_iterations, Since(t0));
  return {r.target_from_source, Since(t0), g.status};
}

// Plain ICP from the identity, same voxels as ours, and a wider first radius (1 m) for a wider basin.
Outcome PlainIcp(const RegistrationCloud& a, const RegistrationCloud& b) {
  const Clock::time_point t0 = Clock::now();
  const RegistrationCloud sa = VoxelDownsample(a, 0.1), sb = VoxelDownsample(b, 0.1);
  const IcpResult r = CoarseToFineIcp(sa, sb, Rigid3d(), {1.0, 0.3, 0.1});
  return {r.target_from_source, Since(t0), r.status};
}

// PCL GICP alone on the full-resolution clouds from the identity.
Outcome GicpFull(const RegistrationCloud& a, const RegistrationCloud& b) {
  const Clock::time_point t0 = Clock::now();
  IcpOptions o;
  o.method = IcpMethod::kGeneralized;
  o.max_correspondence_distance_m = 1.0;
  o.max_iterations = 50;
  const IcpResult r = RefineIcp(a, b, Rigid3d(), o);
  return {r.target_from_source, Since(t0), r.status};
}

bool Within(const Rigid3d& T, const Rigid3d& truth) {
  return TransErrCm(T, truth) <= 3.0 && RotErrDeg(T, truth) <= 0.3;
}

void SectionSpinning(const std::vector<std::pair<std::string, RegistrationCloud>>& scans) {
  std::printf(
      "| scan | copy moved by | method | translation error (cm) | rotation error (deg) | within 3 cm / 0.3 deg | s "
      "|\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  int idx = 0;
  for (const auto& [name, cloud] : scans) {
    for (double yaw : {5.0, 150.0}) {
      const Rigid3d truth = Yawed(yaw, Eigen::Vector3d(1.0, 0.3, 0.05));
      const RegistrationCloud a = Subsample(cloud, 0.5, 0.01, 100 + idx);
      const RegistrationCloud b = TransformCloud(Subsample(cloud, 0.5, 0.01, 200 + idx), truth);
      ++idx;
      char motion[64];
      std::snprintf(motion, sizeof motion, "yaw %.0f deg, (1.0, 0.3, 0.05) m", yaw);
      for (int m = 0; m < 3; ++m) {
        if (m == 2 && yaw > 90) continue;  // GICP from the identity at 150 deg: see the basin table
        const Outcome o = m == 0 ? Ours(a, b) : m == 1 ? PlainIcp(a, b) : GicpFull(a, b);
        const char* mname = m == 0   ? "ours: global + ICP (0.1 m voxels)"
                            : m == 1 ? "plain point-to-plane ICP (0.1 m voxels)"
                                     : "PCL GICP alone, full resolution";
        std::printf("| %s (%zu / %zu pts) | %s | %s | %.2f | %.3f | %s | %.2f |\n", name.c_str(), a.size(), b.size(),
                    motion, mname, TransErrCm(o.T, truth), RotErrDeg(o.T, truth), Within(o.T, truth) ? "yes" : "no",
                    o.seconds);
        std::fflush(stdout);
      }
    }
  }
}

void SectionBasin(const std::vector<std::pair<std::string, RegistrationCloud>>& scans) {
  std::printf("| initial yaw offset (deg) | ours: success | plain ICP: success | ours mean s | ICP mean s |\n");
  std::printf("|---|---|---|---|---|\n");
  for (double yaw = 0; yaw <= 180.0; yaw += 30.0) {
    int ok_ours = 0, ok_icp = 0, n = 0;
    double s_ours = 0, s_icp = 0;
    int idx = 0;
    for (const auto& [name, cloud] : scans) {
      const Rigid3d truth = Yawed(yaw, Eigen::Vector3d(1.0, 0.3, 0.05));
      const RegistrationCloud a = Subsample(cloud, 0.5, 0.01, 300 + idx);
      const RegistrationCloud b = TransformCloud(Subsample(cloud, 0.5, 0.01, 400 + idx), truth);
      ++idx;
      const Outcome o = Ours(a, b), p = PlainIcp(a, b);
      ok_ours += Within(o.T, truth);
      ok_icp += Within(p.T, truth);
      s_ours += o.seconds;
      s_icp += p.seconds;
      ++n;
    }
    std::printf("| %.0f | %d / %d | %d / %d | %.2f | %.2f |\n", yaw, ok_ours, n, ok_icp, n, s_ours / n, s_icp / n);
    std::fflush(stdout);
  }
}

}  // namespace
}  // namespace recon

int main(int argc, char** argv) {
  using namespace recon;
  const std::string section = argc > 1 ? argv[1] : "all";
  if (section == "all" || section == "3dtk") Section3dtk();
  if (section == "all" || section == "spinning" || section == "basin") {
    const auto scans = SpinningScans();
    if (scans.empty()) {
      std::printf("SKIPPED: ../shared/data/kitti_object_velodyne_camera and pjlab_lidar_camera_calib not found\n");
      return 0;
    }
    std::printf("\n");
    if (section != "basin") SectionSpinning(scans);
    std::printf("\n");
    if (section != "spinning") SectionBasin(scans);
  }
  return 0;
}
