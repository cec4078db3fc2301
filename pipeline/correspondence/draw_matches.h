// Pictures of a pair's correspondences like seed 000's Figs. 5-7: source and target colour images
// side by side (target on the right), one line per match coloured by the filter that removed it,
// kept matches in green drawn last, with a legend of counts per reason.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "pipeline/correspondence/filters.h"

namespace recon {

// pixels_*: keypoint pixels of each frame; matches index them. Returns a CV_8UC3 image of
// width 2 W and height H + legend. Colours are fixed per RejectReason.
cv::Mat DrawMatchPicture(const cv::Mat& color_s, const cv::Mat& color_t, const std::vector<Eigen::Vector2f>& pixels_s,
                         const std::vector<Eigen::Vector2f>& pixels_t, const std::vector<Match>& matches,
                         const std::vector<RejectReason>& reasons);
cv::Scalar ReasonColor(RejectReason r);  // BGR

}  // namespace recon
