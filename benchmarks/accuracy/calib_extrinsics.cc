// Accuracy of the camera / LiDAR extrinsic calibration (issue 19) on PJLab, KITTI and the synthetic
// rig: from the reference perturbed by +-3 deg about every axis (the 8 sign combinations; PJLab's
// protocol is the all-positive one, initial_error.txt "3 3 3 0 0 0", applied as T * dT), both
// methods, one frame at a time and (PJLab, synthetic) all frames jointly. Prints one table row per
// run: set, frames, method, perturbation, rotation / translation error against the reference,
// converged (within 0.5 deg and 5 cm), seconds.
//   build/bench/calib_extrinsics [sets: pjlab,kitti,synthetic] [picture folder|-] [key=value ...]
// key=value: ExtrinsicCalibrationOptions fields for every method (YAML values, e.g. scales_px=[20,8,3]);
// method=<m> runs that method only (default: edges, paper, mi).
// RECON_CALIB_CURVES=1: instead, the cost curves of edges (mean capped edge distance, lower is better) and mi
// (mutual information, higher is better) of each real frame along roll, pitch and yaw of T * dT about the
// reference (-5 ... +5 deg in 0.5 deg steps), with the argmin / argmax per axis.
// With a picture folder, the all-positive (PJLab protocol) run of each set writes the stage's
// artifacts (calibration_artifacts.h) to <folder>/<set>_<frames>_<method>/.
#include <yaml-cpp/yaml.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "pipeline/calib/calibration_artifacts.h"
#include "pipeline/calib/calibration_file.h"
#include "pipeline/calib/extrinsic_calibration.h"
#include "pipeline/calib/synthetic_rig.h"
#include "pipeline/config/options.h"
#include "pipeline/io/file_util.h"
#include "pipeline/sources/laser_scan.h"

using namespace recon;

namespace {

std::string g_pictures;
double g_perturb_deg = 3;  // RECON_CALIB_PERTURB_DEG: the perturbation per axis (0 = start at the reference)
bool g_curves = false;     // RECON_CALIB_CURVES: print cost curves instead of calibrating

void Curves(const std::string& label, const CalibrationFrame& f, const Eigen::Matrix4d& reference,
            const ExtrinsicCalibrationOptions& o) {
  static const char* kAxis[3] = {"roll", "pitch", "yaw"};
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<double> angles, edges, mi;
    for (int k = -10; k <= 10; ++k) {
      double d[3] = {0, 0, 0};
      d[axis] = 0.5 * k;
      const Eigen::Matrix4d T = PerturbExtrinsic(reference, d[0], d[1], d[2]);
      angles.push_back(0.5 * k);
      edges.push_back(EdgeAlignmentScore(f, reference, T, o));
      mi.push_back(MutualInformationScore(f, T, o));
    }
    const size_t e = std::min_element(edges.begin(), edges.end()) - edges.begin();
    const size_t m = std::max_element(mi.begin(), mi.end()) - mi.begin();
    std::printf("| %s | %s | %+.1f | %+.1f |", label.c_str(), kAxis[axis], angles[e], angles[m]);
    for (size_t i = 0; i < angles.size(); ++i) std::printf(" %.2f/%.4f", edges[i], mi[i]);
    std::printf(" |\n");
  }
}

struct Summary {
  int runs = 0, converged = 0;
  double rot_sum = 0, tr_sum = 0;
};

void Run(const std::string& set, const std::string& frames_label, const std::vector<CalibrationFrame>& frames,
         const Eigen::Matrix4d& reference, const ExtrinsicCalibrationOptions& o, Summary* s) {
  if (g_curves) {
    if (frames.size() == 1) Curves(set + " " + frames_label, frames[0], reference, o);
    return;
  }
  for (int k = 0; k < 8; ++k) {
    const double a = g_perturb_deg;
    const double r = (k & 1) ? -a : a, p = (k & 2) ? -a : a, y = (k & 4) ? -a : a;
    if (a == 0 && k > 0) break;
    const Eigen::Matrix4d start = PerturbExtrinsic(reference, r, p, y);
    const auto t0 = std::chrono::steady_clock::now();
    const CalibrationResult res = CalibrateExtrinsics(frames, start, o);
    const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double er = RotationErrorDeg(res.camera_from_lidar, reference);
    const double et = TranslationErrorM(res.camera_from_lidar, reference);
    const bool ok = res.converged && er <= 0.5 && et <= 0.05;
    std::printf("| %s | %s | %s | %+g %+g %+g | %.3f | %.4f | %s | %.1f | %s |\n", set.c_str(), frames_label.c_str(),
                o.method.c_str(), r, p, y, er, et, ok ? "yes" : "no", sec,
                res.warnings.empty() ? "" : res.warnings.front().c_str());
    std::fflush(stdout);
    if (k == 0 && !g_pictures.empty()) {
      std::string label = frames_label;
      for (char& ch : label)
        if (ch == '+') ch = '_';
      WriteCalibrationArtifacts(g_pictures + "/" + set + "_" + label + "_" + o.method, res, frames);
    }
    s->runs++;
    s->converged += ok;
    s->rot_sum += er;
    s->tr_sum += et;
  }
}

void Report(const std::string& label, const Summary& s) {
  std::printf("SUMMARY %s: converged %d / %d, mean rotation error %.3f deg, mean translation error %.4f m\n",
              label.c_str(), s.converged, s.runs, s.rot_sum / std::max(1, s.runs), s.tr_sum / std::max(1, s.runs));
}

}  // namespace

int main(int argc, char** argv) {
  const std::string sets = argc > 1 ? argv[1] : "pjlab,kitti,synthetic";
  const std::string data = RECON_SHARED_DATA;
  if (argc > 2 && std::string(argv[2]) != "-") g_pictures = argv[2];
  if (const char* p = std::getenv("RECON_CALIB_PERTURB_DEG")) g_perturb_deg = std::atof(p);
  g_curves = std::getenv("RECON_CALIB_CURVES") != nullptr;
  YAML::Node overrides(YAML::NodeType::Map);
  for (int i = 3; i < argc; ++i) {
    const std::string a = argv[i];
    const size_t eq = a.find('=');
    if (eq == std::string::npos) {
      std::fprintf(stderr, "expected key=value, got %s\n", a.c_str());
      return 2;
    }
    overrides[a.substr(0, eq)] = YAML::Load(a.substr(eq + 1));
    std::printf("option %s\n", a.c_str());
  }
  if (g_curves) {
    std::printf("| frame | axis | edges argmin deg | mi argmax deg | edges px / mi nats at -5 ... +5 deg |\n");
    std::printf("|---|---|---|---|---|\n");
  } else {
    std::printf(
        "| set | frames | method | start dT (roll pitch yaw deg) | rot err deg | trans err m | converged | s | "
        "warning |\n");
    std::printf("|---|---|---|---|---|---|---|---|---|\n");
  }
  std::vector<std::string> methods = {"edges", "paper", "mi"};
  if (overrides["method"]) methods = {overrides["method"].as<std::string>()};
  if (g_curves) methods = {"mi"};
  LaserImageOptions rings;
  rings.layout = "rings";
  for (const std::string& method : methods) {
    ExtrinsicCalibrationOptions o;
    ReadOptions(overrides, "calib", "command line", &o);
    o.method = method;
    if (sets.find("pjlab") != std::string::npos) {
      const std::string dir = data + "/pjlab_lidar_camera_calib";
      if (!DirExists(dir)) {
        std::printf("SKIPPED: ../shared/data/pjlab_lidar_camera_calib not found\n");
      } else {
        std::vector<CalibrationFrame> frames;
        const RigCalibration c = ReadRigCalibrationFile(dir + "/1/calib.txt");
        Summary single, joint;
        for (const char* n : {"1", "2"}) {
          const std::string d = dir + "/" + n;
          frames.push_back(PrepareCalibrationFrame(n, cv::imread(d + "/calib.jpg"), c.camera,
                                                   ReadLaserScan(d + "/calib.pcd"), rings, o));
          Run("pjlab", n, {frames.back()}, c.camera_from_lidar, o, &single);
        }
        Run("pjlab", "1+2", frames, c.camera_from_lidar, o, &joint);
        Report("pjlab single " + method, single);
        Report("pjlab joint " + method, joint);
      }
    }
    if (sets.find("kitti") != std::string::npos) {
      const std::string dir = data + "/kitti_object_velodyne_camera";
      if (!DirExists(dir)) {
        std::printf("SKIPPED: ../shared/data/kitti_object_velodyne_camera not found\n");
      } else {
        Summary single;
        for (const char* n : {"000000", "000001"}) {
          const RigCalibration c = ReadRigCalibrationFile(dir + "/calib/" + n + ".txt");
          const CalibrationFrame f = PrepareCalibrationFrame(n, cv::imread(dir + "/image_2/" + n + ".png"), c.camera,
                                                             ReadLaserScan(dir + "/velodyne/" + n + ".bin"), rings, o);
          Run("kitti", n, {f}, c.camera_from_lidar, o, &single);
        }
        Report("kitti single " + method, single);
      }
    }
    if (sets.find("synthetic") != std::string::npos) {
      const SyntheticRigOptions rig = VgaSyntheticRig(0.01);
      const Eigen::Matrix4d T = SyntheticRigTruth();
      std::vector<CalibrationFrame> frames;
      for (int i = 0; i < 20; ++i) {
        SyntheticRigOptions rig_i = rig;
        rig_i.reflectance = method == "mi";
        const SyntheticRigFrame f = RenderSyntheticRigFrame(rig_i, T, i);
        frames.push_back(
            PrepareCalibrationFrame("s" + std::to_string(i), f.grey, rig.camera, f.scan, LaserImageOptions(), o));
      }
      Summary one, joint;
      Run("synthetic", "0", {frames[0]}, T, o, &one);
      Run("synthetic", "20", frames, T, o, &joint);
      Report("synthetic single " + method, one);
      Report("synthetic 20 frames " + method, joint);
    }
  }
  return 0;
}
