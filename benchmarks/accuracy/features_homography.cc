// Detector repeatability and matching score under known image transformations
// (Mikolajczyk & Schmid protocol, distance-based), for our SURF, U-SURF, and OpenCV SIFT, ORB, AKAZE.
//
// Real frames from ../shared/data (one each from four recordings) are transformed synthetically:
// rotation about the image centre (0, 15, 30, 45, 60, 90 deg), scale about the centre (0.5, 0.75,
// 1.5, 2), Gaussian blur (sigma 1, 2, 3 px) and brightness (+40, -40). The transformed image B has
// the size of A; H maps A pixels to B pixels.
//  - Common region: a keypoint of A counts when H a lies inside B's valid (warped) area eroded by
//    `margin` px; a keypoint of B when H^-1 b lies in A at least `margin` px from its border.
//  - Error of a pair (a, b): |H^-1 b - a| * min(1, scale(H)), i.e. the distance measured in the
//    coarser of the two images (scale(H) = sqrt |det of H's 2x2 part|).
//  - Repeatability = min(#A with a B within eps, #B with an A within eps) / min(nA, nB) in the
//    common region, eps = 1.5 px.
//  - Matching: nearest neighbour of each A descriptor among B's (L2 for float, Hamming for binary;
//    SURF only among keypoints of equal Laplacian sign, as in Bay et al.), ratio test 0.8. A match
//    is correct when its error < eps. matching score = correct / min(nA, nB); precision =
//    correct / matches.
//  - --overlap: instead of the distance, a pair is correct when the overlap error of its regions is
//    below 40 % (Mikolajczyk et al. 2005, circles): each keypoint's region is a circle of radius
//    3 * size / 2 (size = 2 scale for SURF and SIFT), B's mapped into A (centre H^-1 b, radius / scale(H)),
//    both scaled so that A's radius is 30 px; error = 1 - intersection / union. This also checks the
//    scale, which the distance criterion ignores.
// Every detector gets the same keypoint cap (--max-keypoints, default 1500 = DetectorOptions).
//
// Usage: features_homography [--csv FILE] [--max-keypoints N] [--eps PX] [--detectors a,b,...]
//                            [--surf KEY=VALUE]... [--images N] [--extra] [--overlap]
// (--extra adds shifts by 0.5, 1 and 2 px.)
// (--surf sets a SurfOptions field for SURF and U-SURF, e.g. --surf hessian_threshold=6;
//  --surf paper=1 first switches to SurfOptions::Paper().)
// Prints one table (percent) to stdout.
#include <algorithm>
#include <bitset>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "pipeline/features/detector_options.h"

using namespace recon;
namespace fs = std::filesystem;

namespace {

struct Transform {
  std::string name;
  cv::Matx33d H = cv::Matx33d::eye();
  double blur_sigma = 0.0;
  int brightness = 0;
};

cv::Matx33d RotScale(double angle_deg, double scale, cv::Size size) {
  const cv::Point2d c((size.width - 1) * 0.5, (size.height - 1) * 0.5);
  const cv::Mat A = cv::getRotationMatrix2D(c, -angle_deg, scale);  // OpenCV: positive = anticlockwise on screen
  cv::Matx33d H = cv::Matx33d::eye();
  for (int r = 0; r < 2; ++r)
    for (int k = 0; k < 3; ++k) H(r, k) = A.at<double>(r, k);
  return H;
}

std::vector<Transform> Transforms(cv::Size size, bool extra) {
  std::vector<Transform> t;
  for (double a : {0.0, 15.0, 30.0, 45.0, 60.0, 90.0})
    t.push_back({"rot " + std::to_string(int(a)), RotScale(a, 1.0, size)});
  for (double s : {0.5, 0.75, 1.5, 2.0}) {
    std::ostringstream n;
    n << "scale " << s;
    t.push_back({n.str(), RotScale(0.0, s, size)});
  }
  for (double b : {1.0, 2.0, 3.0}) t.push_back({"blur " + std::to_string(int(b)), cv::Matx33d::eye(), b, 0});
  t.push_back({"bright +40", cv::Matx33d::eye(), 0.0, 40});
  t.push_back({"bright -40", cv::Matx33d::eye(), 0.0, -40});
  if (extra) {  // diagnostics: translations probe the sampling grid (integer) and resampling (0.5)
    for (double d : {0.5, 1.0, 2.0}) {
      cv::Matx33d H = cv::Matx33d::eye();
      H(0, 2) = d;
      H(1, 2) = d;
      t.push_back({"shift " + std::to_string(d).substr(0, 3), H});
    }
  }
  return t;
}

cv::Point2d Apply(const cv::Matx33d& H, double x, double y) {
  const cv::Vec3d p = H * cv::Vec3d(x, y, 1.0);
  return {p[0] / p[2], p[1] / p[2]};
}

struct Config {
  std::string label;
  DetectorOptions opts;
};

struct Score {
  double rep = 0, ms = 0, prec = 0, n = 0;
  int count = 0;
};

float DistFloat(const float* a, const float* b, int d) {
  float s = 0.f;
  for (int i = 0; i < d; ++i) {
    const float t = a[i] - b[i];
    s += t * t;
  }
  return s;
}

int DistBinary(const uint8_t* a, const uint8_t* b, int d) {
  int s = 0;
  for (int i = 0; i < d; ++i) s += __builtin_popcount(static_cast<unsigned>(a[i] ^ b[i]));
  return s;
}

// Area of the intersection of two circles of radii r1, r2 whose centres are d apart.
double CircleIntersection(double r1, double r2, double d) {
  if (d >= r1 + r2) return 0.0;
  if (d <= std::abs(r1 - r2)) return M_PI * std::min(r1, r2) * std::min(r1, r2);
  const double a1 = std::acos(std::clamp((d * d + r1 * r1 - r2 * r2) / (2 * d * r1), -1.0, 1.0));
  const double a2 = std::acos(std::clamp((d * d + r2 * r2 - r1 * r1) / (2 * d * r2), -1.0, 1.0));
  return r1 * r1 * (a1 - std::sin(2 * a1) / 2) + r2 * r2 * (a2 - std::sin(2 * a2) / 2);
}

Score Evaluate(const FeatureSet& A, const FeatureSet& B, const cv::Matx33d& H, const cv::Mat& valid_b, cv::Size size_a,
               double eps, double margin, bool overlap) {
  const cv::Matx33d Hi = H.inv();
  const double scale = std::sqrt(std::abs(H(0, 0) * H(1, 1) - H(0, 1) * H(1, 0)));
  const double to_coarse = std::min(1.0, scale);
  std::vector<int> ia, ib;
  std::vector<cv::Point2d> b_in_a;
  for (size_t i = 0; i < A.size(); ++i) {
    const cv::Point2d p = Apply(H, A.keypoints[i].x, A.keypoints[i].y);
    const int u = static_cast<int>(std::lround(p.x)), v = static_cast<int>(std::lround(p.y));
    if (u >= 0 && v >= 0 && u < valid_b.cols && v < valid_b.rows && valid_b.at<uint8_t>(v, u)) ia.push_back(int(i));
  }
  for (size_t j = 0; j < B.size(); ++j) {
    const cv::Point2d p = Apply(Hi, B.keypoints[j].x, B.keypoints[j].y);
    if (p.x >= margin && p.y >= margin && p.x <= size_a.width - 1 - margin && p.y <= size_a.height - 1 - margin)
      ib.push_back(int(j));
  }
  b_in_a.resize(B.size());
  for (size_t j = 0; j < B.size(); ++j) b_in_a[j] = Apply(Hi, B.keypoints[j].x, B.keypoints[j].y);
  Score s;
  const double nmin = static_cast<double>(std::min(ia.size(), ib.size()));
  if (nmin == 0) return s;
  // Distance in the coarser image, or (overlap) eps * overlap error / 0.4, so that "< eps" is the
  // 40 % overlap criterion.
  auto err = [&](int i, int j) {
    const double dx = b_in_a[j].x - A.keypoints[i].x, dy = b_in_a[j].y - A.keypoints[i].y;
    const double d = std::sqrt(dx * dx + dy * dy);
    if (!overlap) return d * to_coarse;
    const double ra = 1.5 * A.keypoints[i].size, rb = 1.5 * B.keypoints[j].size / scale;
    if (!(ra > 0.0 && rb > 0.0)) return 1e30;
    const double k = 30.0 / ra;
    const double inter = CircleIntersection(30.0, rb * k, d * k);
    const double uni = M_PI * (30.0 * 30.0 + rb * k * rb * k) - inter;
    return eps * (1.0 - inter / uni) / 0.4;
  };
  // Repeatability.
  std::vector<char> b_hit(B.size(), 0);
  int a_hits = 0;
  for (int i : ia) {
    bool hit = false;
    for (int j : ib)
      if (err(i, j) < eps) {
        hit = true;
        b_hit[j] = 1;
      }
    a_hits += hit;
  }
  int b_hits = 0;
  for (int j : ib) b_hits += b_hit[j];
  s.rep = std::min(a_hits, b_hits) / nmin;
  // Matching.
  const bool binary = A.kind == DescriptorKind::kBinary;
  const int d = A.descriptors.cols;
  int matches = 0, correct = 0;
  for (int i : ia) {
    double best = 1e30, second = 1e30;
    int best_j = -1;
    for (int j : ib) {
      if (A.keypoints[i].laplacian_sign != B.keypoints[j].laplacian_sign) continue;
      const double dist = binary ? DistBinary(A.descriptors.ptr<uint8_t>(i), B.descriptors.ptr<uint8_t>(j), d)
                                 : std::sqrt(DistFloat(A.descriptors.ptr<float>(i), B.descriptors.ptr<float>(j), d));
      if (dist < best) {
        second = best;
        best = dist;
        best_j = j;
      } else if (dist < second) {
        second = dist;
      }
    }
    if (best_j < 0 || !(best < 0.8 * second)) continue;
    ++matches;
    if (err(i, best_j) < eps) ++correct;
  }
  s.ms = correct / nmin;
  s.prec = matches > 0 ? double(correct) / matches : 0.0;
  s.n = 0.5 * (ia.size() + ib.size());
  s.count = 1;
  return s;
}

std::vector<std::string> Images(const fs::path& data, int max_images) {
  const std::vector<fs::path> candidates = {
      data / "tum_fr1_desk_9frames" / "rgb" / "1305031453.359684.png",
      data / "tum_fr1_rpy_450_649" / "rgb" / "1305031244.529690.png",
      data / "tum_fr3_cabinet_58keyframes" / "raw_imgs" / "0010_rgb_raw.jpg",
      data / "sevenscenes_redkitchen_first250" / "frames" / "frame-000100.color.jpg",
  };
  std::vector<std::string> out;
  for (const fs::path& p : candidates)
    if (fs::exists(p) && static_cast<int>(out.size()) < max_images) out.push_back(p.string());
  return out;
}

// "key=value" for the SURF options that matter for tuning (command line --surf, repeatable).
void SetSurfOption(const std::string& kv, SurfOptions* o) {
  const size_t eq = kv.find('=');
  if (eq == std::string::npos) throw std::runtime_error("--surf expects key=value, got " + kv);
  const std::string k = kv.substr(0, eq);
  const double v = std::stod(kv.substr(eq + 1));
  if (k == "paper") {
    if (v != 0.0) *o = SurfOptions::Paper();
  } else if (k == "hessian_threshold")
    o->hessian_threshold = v;
  else if (k == "initial_step")
    o->initial_step = static_cast<int>(v);
  else if (k == "octaves")
    o->octaves = static_cast<int>(v);
  else if (k == "intervals")
    o->intervals = static_cast<int>(v);
  else if (k == "max_interp_offset")
    o->max_interp_offset = v;
  else if (k == "refine_iterations")
    o->refine_iterations = static_cast<int>(v);
  else if (k == "edge_ratio")
    o->edge_ratio = v;
  else if (k == "scale_dependent_weight")
    o->scale_dependent_weight = v != 0.0;
  else if (k == "pyramid")
    o->pyramid = v != 0.0;
  else if (k == "levels_per_octave")
    o->levels_per_octave = static_cast<int>(v);
  else if (k == "pre_blur_sigma")
    o->pre_blur_sigma = v;
  else if (k == "msurf")
    o->msurf = v != 0.0;
  else if (k == "gradients_from_levels")
    o->gradients_from_levels = v != 0.0;
  else if (k == "mirror_border")
    o->mirror_border = v != 0.0;
  else if (k == "border_margin")
    o->border_margin = static_cast<int>(v);
  else
    throw std::runtime_error("--surf: unknown key " + k);
}

}  // namespace

int main(int argc, char** argv) {
  std::string csv_path;
  int max_keypoints = 1500;
  double eps = 1.5, margin = 5.0;
  std::string detectors = "surf,usurf,sift,orb,akaze";
  int max_images = 4;
  bool extra = false, overlap = false;
  std::vector<std::string> surf_settings;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--csv")
      csv_path = next();
    else if (a == "--max-keypoints")
      max_keypoints = std::stoi(next());
    else if (a == "--eps")
      eps = std::stod(next());
    else if (a == "--detectors")
      detectors = next();
    else if (a == "--surf")
      surf_settings.push_back(next());
    else if (a == "--images")
      max_images = std::stoi(next());
    else if (a == "--extra")
      extra = true;
    else if (a == "--overlap")
      overlap = true;
    else {
      std::fprintf(stderr,
                   "usage: %s [--csv FILE] [--max-keypoints N] [--eps PX] [--detectors surf,usurf,sift,orb,akaze]"
                   " [--surf KEY=VALUE]... [--images N] [--extra] [--overlap]\n",
                   argv[0]);
      return 2;
    }
  }
  cv::setNumThreads(1);
  const std::vector<std::string> images = Images(RECON_SHARED_DATA, max_images);
  if (images.empty()) {
    std::printf("SKIPPED: ../shared/data not found (%s)\n", RECON_SHARED_DATA);
    return 0;
  }
  std::vector<Config> configs;
  std::stringstream ds(detectors);
  for (std::string d; std::getline(ds, d, ',');) {
    Config c;
    c.label = d;
    c.opts.max_keypoints = max_keypoints;
    if (d == "usurf") {
      c.opts.type = DetectorType::kSurf;
      c.opts.surf.upright = true;
      c.label = "U-SURF";
    } else {
      if (!DetectorTypeNamed(d, &c.opts.type)) throw std::invalid_argument("unknown detector " + d);
      if (d == "surf") c.label = "SURF";
    }
    if (c.opts.type == DetectorType::kSurf)
      for (const std::string& kv : surf_settings) SetSurfOption(kv, &c.opts.surf);
    c.opts.Check();
    configs.push_back(c);
  }

  std::vector<std::vector<Score>> table;  // [transform][config]
  std::vector<Transform> transforms;
  std::vector<double> mean_kps(configs.size(), 0.0);
  for (const std::string& path : images) {
    cv::Mat A = cv::imread(path, cv::IMREAD_GRAYSCALE);
    if (A.empty()) continue;
    if (A.size() != cv::Size(640, 480)) cv::resize(A, A, cv::Size(640, 480), 0, 0, cv::INTER_AREA);
    transforms = Transforms(A.size(), extra);
    if (table.empty()) table.assign(transforms.size(), std::vector<Score>(configs.size()));
    std::vector<FeatureSet> fa;
    for (size_t c = 0; c < configs.size(); ++c) {
      fa.push_back(DetectFeatures(A, configs[c].opts));
      mean_kps[c] += fa.back().size() / double(images.size());
    }
    const cv::Mat ones(A.size(), CV_8UC1, cv::Scalar(255));
    for (size_t t = 0; t < transforms.size(); ++t) {
      const Transform& tr = transforms[t];
      cv::Mat B, valid;
      cv::warpPerspective(A, B, cv::Mat(tr.H), A.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
      cv::warpPerspective(ones, valid, cv::Mat(tr.H), A.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar(0));
      cv::erode(valid, valid,
                cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * int(margin) + 1, 2 * int(margin) + 1)));
      if (tr.blur_sigma > 0) cv::GaussianBlur(B, B, cv::Size(0, 0), tr.blur_sigma);
      if (tr.brightness != 0) B.convertTo(B, CV_8U, 1.0, tr.brightness);
      for (size_t c = 0; c < configs.size(); ++c) {
        const FeatureSet fb = DetectFeatures(B, configs[c].opts);
        const Score s = Evaluate(fa[c], fb, tr.H, valid, A.size(), eps, margin, overlap);
        Score& acc = table[t][c];
        acc.rep += s.rep;
        acc.ms += s.ms;
        acc.prec += s.prec;
        acc.n += s.n;
        acc.count += 1;
      }
    }
  }

  if (overlap)
    std::printf(
        "Repeatability / matching score / precision, %%, mean over %zu images, overlap error < 40 %%, cap %d "
        "keypoints\n",
        images.size(), max_keypoints);
  else
    std::printf("Repeatability / matching score / precision, %%, mean over %zu images, eps %.1f px, cap %d keypoints\n",
                images.size(), eps, max_keypoints);
  std::printf("%-11s", "transform");
  for (const Config& c : configs) std::printf(" | %-17s", c.label.c_str());
  std::printf("\n%-11s", "");
  for (size_t c = 0; c < configs.size(); ++c) std::printf(" | %5s %5s %5s", "rep", "ms", "prec");
  std::printf("\n");
  std::ofstream csv;
  if (!csv_path.empty()) {
    csv.open(csv_path);
    csv << "transform,detector,repeatability,matching_score,precision,mean_keypoints_common\n";
  }
  for (size_t t = 0; t < transforms.size(); ++t) {
    std::printf("%-11s", transforms[t].name.c_str());
    for (size_t c = 0; c < configs.size(); ++c) {
      const Score& s = table[t][c];
      const double k = std::max(1, s.count);
      std::printf(" | %5.1f %5.1f %5.1f", 100 * s.rep / k, 100 * s.ms / k, 100 * s.prec / k);
      if (csv.is_open())
        csv << transforms[t].name << "," << configs[c].label << "," << s.rep / k << "," << s.ms / k << "," << s.prec / k
            << "," << s.n / k << "\n";
    }
    std::printf("\n");
  }
  std::printf("%-11s", "keypoints");
  for (size_t c = 0; c < configs.size(); ++c) std::printf(" | %-17.0f", mean_kps[c]);
  std::printf("\n");
  return 0;
}
