// Why are "kept" correspondences false against the reference poses? One CSV row per match with
// depth on both sides, from a session's workspace after filter_correspondences:
//   correspondence_truth_analysis <session_dir> [groundtruth.txt [associations.txt]] > matches.csv
// Columns:
//   i, j, k, reason            pair, match index, RejectReason name (kept = survived the chain)
//   zs, zt                      keypoint depths, m
//   r_gt                        |T_gt p_s - p_t| with the frame index's poses (what quality.csv uses), m
//   r_interp                    same with the mocap poses interpolated (slerp) at the exact colour
//                               time stamps instead of the nearest mocap sample (-1 without groundtruth.txt)
//   r_est                       residual under the pair's RANSAC transform (-1 without one), m
//   spread_s, spread_t          max - min of the valid depths in the 7 x 7 window around each
//                               keypoint pixel of the extracted depth image, m
//   holes_s, holes_t            invalid depth pixels in that window
//   dt_cd_s, dt_cd_t            depth minus colour time stamp of each frame, s (0 without associations.txt)
//   rot_deg                     true rotation between the two frames, degrees
// The reference-pose part mirrors stages/filter_correspondences (quality.csv) exactly.
// On stderr: the median rotation (deg) and translation (mm) error of the pairs' RANSAC transforms
// against the reference poses.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/correspondence/corr_file.h"
#include "pipeline/features/feature_file.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/io/tum_trajectory.h"

namespace recon {
namespace {

// Mocap pose at time t, slerp between the bracketing samples (nullopt outside the trajectory).
bool Interpolate(const std::vector<StampedPose>& gt, double t, Rigid3d* out) {
  auto it = std::lower_bound(gt.begin(), gt.end(), t, [](const StampedPose& r, double v) { return r.timestamp_s < v; });
  if (it == gt.begin() || it == gt.end()) return false;
  const StampedPose& a = *(it - 1);
  const StampedPose& b = *it;
  const double w = (t - a.timestamp_s) / (b.timestamp_s - a.timestamp_s);
  out->rotation = a.world_from_cam.rotation.slerp(w, b.world_from_cam.rotation);
  out->translation = (1 - w) * a.world_from_cam.translation + w * b.world_from_cam.translation;
  return true;
}

void Window(const cv::Mat& depth, float u, float v, float* spread, int* holes) {
  const int u0 = static_cast<int>(std::lround(u)), v0 = static_cast<int>(std::lround(v));
  float lo = 1e9f, hi = -1e9f;
  *holes = 0;
  for (int dv = -3; dv <= 3; ++dv)
    for (int du = -3; du <= 3; ++du) {
      const int x = u0 + du, y = v0 + dv;
      const float z = (x >= 0 && y >= 0 && x < depth.cols && y < depth.rows) ? depth.at<float>(y, x) : 0.f;
      if (!(std::isfinite(z) && z > 0)) {
        ++*holes;
        continue;
      }
      lo = std::min(lo, z);
      hi = std::max(hi, z);
    }
  *spread = hi >= lo ? hi - lo : 0.f;
}

int Run(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s <session_dir> [groundtruth.txt [associations.txt]]\n", argv[0]);
    return 2;
  }
  const std::string session = argv[1];
  const std::string frames_dir = JoinPath(session, "10_frames");
  const FrameIndex index = ReadFrameIndex(JoinPath(frames_dir, kFrameIndexName));
  std::vector<StampedPose> gt;
  if (argc > 2) {
    gt = ReadTumTrajectory(argv[2]);
    std::stable_sort(gt.begin(), gt.end(),
                     [](const StampedPose& a, const StampedPose& b) { return a.timestamp_s < b.timestamp_s; });
  }
  std::map<long long, double> depth_dt;  // colour stamp (us) -> depth - colour, s
  if (argc > 3) {
    std::ifstream in(argv[3]);
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#') continue;
      std::istringstream ss(line);
      double t1, t2;
      std::string p1, p2;
      if (ss >> t1 >> p1 >> t2 >> p2) depth_dt[std::llround(t1 * 1e6)] = t2 - t1;
    }
  }
  std::printf("i,j,k,reason,zs,zt,r_gt,r_interp,r_est,spread_s,spread_t,holes_s,holes_t,dt_cd_s,dt_cd_t,rot_deg\n");
  const std::string corr_dir = JoinPath(session, "30_correspondences");
  std::ifstream pairs(JoinPath(corr_dir, "pairs.tsv"));
  std::string row;
  std::vector<double> rot_err, trans_err;
  while (std::getline(pairs, row)) {
    if (row.empty() || row[0] == '#') continue;
    std::istringstream rs(row);
    FramePair pr;
    if (!(rs >> pr.i >> pr.j)) continue;
    const PairCorrespondences c = ReadCorrFile(JoinPath(corr_dir, CorrFileName(pr)));
    const FrameEntry& ei = index.frames[c.pair.i];
    const FrameEntry& ej = index.frames[c.pair.j];
    if (!ei.has_pose || !ej.has_pose) continue;
    const FeatureSet fs =
        ReadFeatureFile(JoinPath(JoinPath(session, "20_features"), FeatureFileName(c.pair.i))).features;
    const FeatureSet ft =
        ReadFeatureFile(JoinPath(JoinPath(session, "20_features"), FeatureFileName(c.pair.j))).features;
    const cv::Mat ds = LoadExtractedFrame(frames_dir, index, ei).depth_m;
    const cv::Mat dt = LoadExtractedFrame(frames_dir, index, ej).depth_m;
    const Rigid3d j_from_i = ej.world_from_cam.Inverse() * ei.world_from_cam;
    Rigid3d wi, wj;
    const double ti = ei.timestamp_ns * 1e-9, tj = ej.timestamp_ns * 1e-9;
    const bool interp = !gt.empty() && Interpolate(gt, ti, &wi) && Interpolate(gt, tj, &wj);
    const Rigid3d j_from_i_interp = interp ? wj.Inverse() * wi : Rigid3d();
    auto dtof = [&](double t) {
      auto it = depth_dt.find(std::llround(t * 1e6));
      return it == depth_dt.end() ? 0.0 : it->second;
    };
    const double rot_deg = Eigen::AngleAxisd(j_from_i.rotation).angle() * 180.0 / M_PI;
    if (c.has_transform) {
      const Rigid3d e = c.j_from_i * j_from_i.Inverse();
      rot_err.push_back(e.AngleRad() * 180.0 / M_PI);
      trans_err.push_back((c.j_from_i.translation - j_from_i.translation).norm() * 1000.0);
    }
    for (size_t k = 0; k < c.matches.size(); ++k) {
      const int a = c.matches[k].s, b = c.matches[k].t;
      if (!fs.HasDepth(a) || !ft.HasDepth(b)) continue;
      const Eigen::Vector3d ps = fs.points_cam[a].cast<double>(), pt = ft.points_cam[b].cast<double>();
      float sps, spt;
      int hs, ht;
      Window(ds, fs.keypoints[a].x, fs.keypoints[a].y, &sps, &hs);
      Window(dt, ft.keypoints[b].x, ft.keypoints[b].y, &spt, &ht);
      std::printf("%u,%u,%zu,%s,%.4f,%.4f,%.5f,%.5f,%.5f,%.4f,%.4f,%d,%d,%.4f,%.4f,%.3f\n", c.pair.i, c.pair.j, k,
                  ToString(c.reasons[k]), ps.z(), pt.z(), (j_from_i * ps - pt).norm(),
                  interp ? (j_from_i_interp * ps - pt).norm() : -1.0,
                  c.has_transform ? (c.j_from_i * ps - pt).norm() : -1.0, sps, spt, hs, ht, dtof(ti), dtof(tj),
                  rot_deg);
    }
  }
  auto median = [](std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  std::fprintf(stderr, "%zu pairs with a RANSAC transform: median error %.3f deg, %.2f mm\n", rot_err.size(),
               median(rot_err), median(trans_err));
  return 0;
}

}  // namespace
}  // namespace recon

int main(int argc, char** argv) {
  try {
    return recon::Run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
