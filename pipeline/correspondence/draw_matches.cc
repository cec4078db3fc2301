#include "pipeline/correspondence/draw_matches.h"

#include <opencv2/imgproc.hpp>

#include "pipeline/core/error.h"

namespace recon {

cv::Scalar ReasonColor(RejectReason r) {
  switch (r) {
    case RejectReason::kKept:
      return {40, 220, 40};
    case RejectReason::kRatio:
      return {150, 150, 150};
    case RejectReason::kMutual:
      return {110, 110, 110};
    case RejectReason::kAngle:
      return {0, 0, 255};
    case RejectReason::kNoDepth:
      return {200, 200, 0};
    case RejectReason::kDistance:
      return {0, 140, 255};
    case RejectReason::kRigidDistance:
      return {0, 200, 255};
    case RejectReason::kArea:
      return {255, 0, 200};
    case RejectReason::kCurvature:
      return {255, 120, 0};
    case RejectReason::kRansac:
      return {60, 60, 220};
  }
  return {255, 255, 255};
}

cv::Mat DrawMatchPicture(const cv::Mat& color_s, const cv::Mat& color_t, const std::vector<Eigen::Vector2f>& pixels_s,
                         const std::vector<Eigen::Vector2f>& pixels_t, const std::vector<Match>& matches,
                         const std::vector<RejectReason>& reasons) {
  RECON_CHECK(matches.size() == reasons.size());
  const int w = color_s.cols, h = std::max(color_s.rows, color_t.rows);
  const int legend_h = 22 * ((kNumRejectReasons + 4) / 5) + 8;
  cv::Mat img(h + legend_h, w + color_t.cols, CV_8UC3, cv::Scalar(255, 255, 255));
  color_s.copyTo(img(cv::Rect(0, 0, color_s.cols, color_s.rows)));
  color_t.copyTo(img(cv::Rect(w, 0, color_t.cols, color_t.rows)));
  int counts[kNumRejectReasons] = {0};
  // Rejected first, kept on top.
  for (int pass = 0; pass < 2; ++pass)
    for (size_t k = 0; k < matches.size(); ++k) {
      const bool kept = reasons[k] == RejectReason::kKept;
      if (kept != (pass == 1)) continue;
      if (reasons[k] == RejectReason::kRatio || reasons[k] == RejectReason::kMutual) continue;  // not matches
      const Eigen::Vector2f& a = pixels_s[matches[k].s];
      const Eigen::Vector2f& b = pixels_t[matches[k].t];
      const cv::Point pa(cvRound(a.x()), cvRound(a.y())), pb(cvRound(b.x()) + w, cvRound(b.y()));
      cv::line(img, pa, pb, ReasonColor(reasons[k]), 1, cv::LINE_AA);
      cv::circle(img, pa, 2, ReasonColor(reasons[k]), -1, cv::LINE_AA);
      cv::circle(img, pb, 2, ReasonColor(reasons[k]), -1, cv::LINE_AA);
    }
  for (RejectReason r : reasons) ++counts[static_cast<int>(r)];
  int slot = 0;
  for (int r = 0; r < kNumRejectReasons; ++r) {
    if (r == static_cast<int>(RejectReason::kRatio) || r == static_cast<int>(RejectReason::kMutual)) continue;
    const int x = 10 + (slot % 5) * ((2 * w) / 5), y = h + 18 + 22 * (slot / 5);
    cv::rectangle(img, cv::Rect(x, y - 10, 14, 10), ReasonColor(static_cast<RejectReason>(r)), -1);
    cv::putText(img, std::string(ToString(static_cast<RejectReason>(r))) + ": " + std::to_string(counts[r]),
                cv::Point(x + 20, y), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    ++slot;
  }
  return img;
}

}  // namespace recon
