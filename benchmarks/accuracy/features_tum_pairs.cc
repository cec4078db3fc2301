// Fraction of descriptor matches consistent with the true motion, per detector, on real
// consecutive TUM frames (../shared/data/tum_fr1_rpy_450_649).
//
// For every 5th frame i (i = 0, 5, 10, ...) and j = i + gap (default gap 1): detect in both
// (DetectorOptions defaults, cap 1500), match i -> j by nearest neighbour with Lowe's ratio test 0.8
// (L2 / Hamming; SURF only among equal Laplacian signs). A match is "checkable" when its keypoint in
// i has a valid depth at the rounded pixel; it is correct when the back-projected point, moved by
// the ground-truth relative pose j_from_i = (world_from_j)^-1 world_from_i, projects within 3 px of
// the matched keypoint in j. The images are not undistorted: keypoints are undistorted with the
// freiburg1 Brown-Conrady coefficients before back-projection and the moved point is projected with
// distortion (--no-distortion ignores it). Ground truth is interpolated at the colour timestamp.
// Reported per detector: mean keypoints, matches, checkable matches, correct fraction
// (sum correct / sum checkable) and mean correct matches per pair.
//
// NOTE: this program reads associations.txt / groundtruth.txt and the PNGs itself; it will move
// onto pipeline/sources (OpenTumFolder, LoadColor, LoadDepthMetres) once that module exists.
//
// Usage: features_tum_pairs [--gap N] [--every N] [--px PX] [--detectors surf,usurf,sift,orb,akaze]
//                           [--no-distortion]
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "pipeline/features/detector_options.h"

using namespace recon;
namespace fs = std::filesystem;

namespace {

struct Pose {
  double t;
  Eigen::Vector3d p;
  Eigen::Quaterniond q;
};

std::vector<Pose> ReadGroundTruth(const fs::path& file) {
  std::ifstream in(file);
  std::vector<Pose> out;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    Pose p;
    double qx, qy, qz, qw;  // TUM order: tx ty tz qx qy qz qw
    if (ss >> p.t >> p.p.x() >> p.p.y() >> p.p.z() >> qx >> qy >> qz >> qw) {
      p.q = Eigen::Quaterniond(qw, qx, qy, qz).normalized();
      out.push_back(p);
    }
  }
  return out;
}

// world_from_cam at time t (linear / slerp between the bracketing samples); false outside.
bool PoseAt(const std::vector<Pose>& gt, double t, Eigen::Isometry3d* out) {
  auto it = std::lower_bound(gt.begin(), gt.end(), t, [](const Pose& p, double v) { return p.t < v; });
  if (it == gt.begin() || it == gt.end()) return false;
  const Pose& b = *it;
  const Pose& a = *(it - 1);
  if (b.t - a.t > 0.05) return false;
  const double w = (t - a.t) / (b.t - a.t);
  out->setIdentity();
  out->linear() = a.q.slerp(w, b.q).toRotationMatrix();
  out->translation() = (1 - w) * a.p + w * b.p;
  return true;
}

int Hamming(const uint8_t* a, const uint8_t* b, int d) {
  int s = 0;
  for (int i = 0; i < d; ++i) s += __builtin_popcount(static_cast<unsigned>(a[i] ^ b[i]));
  return s;
}

// Ratio-test matches i -> j: pairs (index in a, index in b).
std::vector<std::pair<int, int>> Match(const FeatureSet& a, const FeatureSet& b, double ratio) {
  std::vector<std::pair<int, int>> out;
  const int d = a.descriptors.cols;
  for (int i = 0; i < static_cast<int>(a.size()); ++i) {
    double best = 1e30, second = 1e30;
    int best_j = -1;
    for (int j = 0; j < static_cast<int>(b.size()); ++j) {
      if (a.keypoints[i].laplacian_sign != b.keypoints[j].laplacian_sign) continue;
      double dist;
      if (a.kind == DescriptorKind::kBinary) {
        dist = Hamming(a.descriptors.ptr<uint8_t>(i), b.descriptors.ptr<uint8_t>(j), d);
      } else {
        const float* p = a.descriptors.ptr<float>(i);
        const float* q = b.descriptors.ptr<float>(j);
        float s = 0.f;
        for (int k = 0; k < d; ++k) s += (p[k] - q[k]) * (p[k] - q[k]);
        dist = std::sqrt(s);
      }
      if (dist < best) {
        second = best;
        best = dist;
        best_j = j;
      } else if (dist < second) {
        second = dist;
      }
    }
    if (best_j >= 0 && best < ratio * second) out.emplace_back(i, best_j);
  }
  return out;
}

struct Totals {
  double keypoints = 0, matches = 0, checkable = 0, correct = 0;
  int pairs = 0;
};

}  // namespace

int main(int argc, char** argv) {
  int gap = 1, every = 5;
  double max_px = 3.0;
  bool distortion = true;
  std::string detectors = "surf,usurf,sift,orb,akaze";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--gap" && i + 1 < argc)
      gap = std::stoi(argv[++i]);
    else if (a == "--every" && i + 1 < argc)
      every = std::stoi(argv[++i]);
    else if (a == "--px" && i + 1 < argc)
      max_px = std::stod(argv[++i]);
    else if (a == "--detectors" && i + 1 < argc)
      detectors = argv[++i];
    else if (a == "--no-distortion")
      distortion = false;
    else {
      std::fprintf(stderr, "usage: %s [--gap N] [--every N] [--px PX] [--detectors list] [--no-distortion]\n", argv[0]);
      return 2;
    }
  }
  cv::setNumThreads(1);
  const fs::path root = fs::path(RECON_SHARED_DATA) / "tum_fr1_rpy_450_649";
  if (!fs::exists(root / "associations.txt")) {
    std::printf("SKIPPED: ../shared/data not found (%s)\n", root.string().c_str());
    return 0;
  }
  struct Rec {
    double t;
    std::string rgb, depth;
  };
  std::vector<Rec> recs;
  {
    std::ifstream in(root / "associations.txt");
    for (std::string line; std::getline(in, line);) {
      std::istringstream ss(line);
      Rec r;
      double td;
      if (ss >> r.t >> r.rgb >> td >> r.depth) recs.push_back(r);
    }
  }
  const std::vector<Pose> gt = ReadGroundTruth(root / "groundtruth.txt");
  // freiburg1 colour camera (TUM): fx fy cx cy and k1 k2 p1 p2 k3.
  const cv::Matx33d K(517.3, 0, 318.6, 0, 516.5, 255.3, 0, 0, 1);
  cv::Mat dist = (cv::Mat_<double>(1, 5) << 0.2624, -0.9531, -0.0054, 0.0026, 1.1633);
  if (!distortion) dist = cv::Mat::zeros(1, 5, CV_64F);

  std::vector<std::pair<std::string, DetectorOptions>> configs;
  std::stringstream ds(detectors);
  for (std::string d; std::getline(ds, d, ',');) {
    DetectorOptions o;
    if (!DetectorTypeNamed(d == "usurf" ? "surf" : d, &o.type)) throw std::invalid_argument("unknown detector " + d);
    if (d == "usurf") o.surf.upright = true;
    o.Check();
    configs.emplace_back(d == "usurf" ? "U-SURF" : (d == "surf" ? "SURF" : d), o);
  }
  std::vector<Totals> totals(configs.size());
  for (size_t i = 0; i + gap < recs.size(); i += every) {
    const Rec& ri = recs[i];
    const Rec& rj = recs[i + gap];
    Eigen::Isometry3d w_from_i, w_from_j;
    if (!PoseAt(gt, ri.t, &w_from_i) || !PoseAt(gt, rj.t, &w_from_j)) continue;
    const Eigen::Isometry3d j_from_i = w_from_j.inverse() * w_from_i;
    const cv::Mat ci = cv::imread((root / ri.rgb).string(), cv::IMREAD_COLOR);
    const cv::Mat cj = cv::imread((root / rj.rgb).string(), cv::IMREAD_COLOR);
    const cv::Mat di = cv::imread((root / ri.depth).string(), cv::IMREAD_UNCHANGED);
    if (ci.empty() || cj.empty() || di.type() != CV_16UC1) {
      std::fprintf(stderr, "cannot read frame %zu or %zu\n", i, i + gap);
      return 3;
    }
    for (size_t c = 0; c < configs.size(); ++c) {
      const FeatureSet fi = DetectFeatures(ci, configs[c].second);
      const FeatureSet fj = DetectFeatures(cj, configs[c].second);
      const std::vector<std::pair<int, int>> matches = Match(fi, fj, 0.8);
      std::vector<cv::Point2f> px;
      std::vector<double> z;
      std::vector<int> which;
      for (size_t m = 0; m < matches.size(); ++m) {
        const Keypoint& k = fi.keypoints[matches[m].first];
        const int u = static_cast<int>(std::lround(k.x)), v = static_cast<int>(std::lround(k.y));
        if (u < 0 || v < 0 || u >= di.cols || v >= di.rows) continue;
        const uint16_t raw = di.at<uint16_t>(v, u);
        if (raw == 0) continue;
        px.emplace_back(k.x, k.y);
        z.push_back(raw / 5000.0);
        which.push_back(static_cast<int>(m));
      }
      int correct = 0;
      if (!px.empty()) {
        std::vector<cv::Point2f> norm;
        cv::undistortPoints(px, norm, K, dist);
        std::vector<cv::Point3d> moved;
        for (size_t k = 0; k < norm.size(); ++k) {
          const Eigen::Vector3d p_i(norm[k].x * z[k], norm[k].y * z[k], z[k]);
          const Eigen::Vector3d p_j = j_from_i * p_i;
          moved.emplace_back(p_j.x(), p_j.y(), p_j.z());
        }
        std::vector<cv::Point2d> proj;
        cv::projectPoints(moved, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, dist, proj);
        for (size_t k = 0; k < proj.size(); ++k) {
          if (moved[k].z <= 0) continue;
          const Keypoint& kj = fj.keypoints[matches[which[k]].second];
          if (std::hypot(proj[k].x - kj.x, proj[k].y - kj.y) <= max_px) ++correct;
        }
      }
      Totals& t = totals[c];
      t.keypoints += 0.5 * (fi.size() + fj.size());
      t.matches += matches.size();
      t.checkable += px.size();
      t.correct += correct;
      t.pairs += 1;
    }
  }
  std::printf("tum_fr1_rpy_450_649: pairs (i, i+%d) for every %d-th i, ratio 0.8, correct within %.1f px%s\n", gap,
              every, max_px, distortion ? "" : " (distortion ignored)");
  std::printf("%-8s %6s %10s %9s %10s %9s %14s\n", "detector", "pairs", "keypoints", "matches", "checkable", "correct",
              "correct/pair");
  for (size_t c = 0; c < configs.size(); ++c) {
    const Totals& t = totals[c];
    const double n = std::max(1, t.pairs);
    std::printf("%-8s %6d %10.0f %9.0f %10.0f %8.1f%% %14.0f\n", configs[c].first.c_str(), t.pairs, t.keypoints / n,
                t.matches / n, t.checkable / n, t.checkable > 0 ? 100.0 * t.correct / t.checkable : 0.0, t.correct / n);
  }
  return 0;
}
