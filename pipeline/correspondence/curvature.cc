#include "pipeline/correspondence/curvature.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>

#include "pipeline/core/error.h"

namespace recon {

std::vector<float> ComputeKeypointCurvatures(const cv::Mat& depth_m, const Intrinsics& intr,
                                             const std::vector<Eigen::Vector2f>& pixels,
                                             const CurvatureFilterOptions& opts) {
  if (depth_m.type() != CV_32FC1) throw InputError("depth", "depth image must be CV_32FC1 metres");
  opts.Check();
  std::vector<float> out(pixels.size(), std::numeric_limits<float>::quiet_NaN());
  const double r = opts.radius_m, r2 = r * r;
  const double ifx = 1.0 / intr.fx, ify = 1.0 / intr.fy;
  const int w = depth_m.cols, h = depth_m.rows;
  for (size_t k = 0; k < pixels.size(); ++k) {
    const int u0 = static_cast<int>(std::lround(pixels[k].x())), v0 = static_cast<int>(std::lround(pixels[k].y()));
    if (u0 < 0 || v0 < 0 || u0 >= w || v0 >= h) continue;
    const double z0 = depth_m.at<float>(v0, u0);
    if (!(z0 > 0) || !std::isfinite(z0)) continue;
    const double x0 = (u0 - intr.cx) * ifx * z0, y0 = (v0 - intr.cy) * ify * z0;
    const int half_u = static_cast<int>(std::ceil(r * intr.fx / z0));
    const int half_v = static_cast<int>(std::ceil(r * intr.fy / z0));
    // Strides so that at most max_samples_per_axis samples per axis; grid anchored on the centre.
    const int su = std::max(1, (2 * half_u + opts.max_samples_per_axis) / opts.max_samples_per_axis);
    const int sv = std::max(1, (2 * half_v + opts.max_samples_per_axis) / opts.max_samples_per_axis);
    const int nu = half_u / su, nv = half_v / sv;
    // Moments of d = q - p0 (centred on the keypoint for numerical stability).
    double n = 0, sx = 0, sy = 0, sz = 0, sxx = 0, sxy = 0, sxz = 0, syy = 0, syz = 0, szz = 0;
    for (int jv = -nv; jv <= nv; ++jv) {
      const int v = v0 + jv * sv;
      if (v < 0 || v >= h) continue;
      const float* row = depth_m.ptr<float>(v);
      const double ry = (v - intr.cy) * ify;
      for (int ju = -nu; ju <= nu; ++ju) {
        const int u = u0 + ju * su;
        if (u < 0 || u >= w) continue;
        const double z = row[u];
        if (!(z > 0) || !std::isfinite(z)) continue;
        const double dx = (u - intr.cx) * ifx * z - x0, dy = ry * z - y0, dz = z - z0;
        if (dx * dx + dy * dy + dz * dz > r2) continue;
        n += 1;
        sx += dx;
        sy += dy;
        sz += dz;
        sxx += dx * dx;
        sxy += dx * dy;
        sxz += dx * dz;
        syy += dy * dy;
        syz += dy * dz;
        szz += dz * dz;
      }
    }
    if (n < opts.min_neighbors) continue;
    const double mx = sx / n, my = sy / n, mz = sz / n;
    Eigen::Matrix3d c;
    c(0, 0) = sxx / n - mx * mx;
    c(0, 1) = c(1, 0) = sxy / n - mx * my;
    c(0, 2) = c(2, 0) = sxz / n - mx * mz;
    c(1, 1) = syy / n - my * my;
    c(1, 2) = c(2, 1) = syz / n - my * mz;
    c(2, 2) = szz / n - mz * mz;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
    es.computeDirect(c, Eigen::EigenvaluesOnly);
    const Eigen::Vector3d ev = es.eigenvalues().cwiseMax(0.0);  // ascending
    const double sum = ev.sum();
    out[k] = sum > 0 ? static_cast<float>(ev(0) / sum) : 0.f;
  }
  return out;
}

}  // namespace recon
