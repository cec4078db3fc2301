#include "pipeline/features/surf.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <cstdint>
#if defined(__AVX2__)
#include <immintrin.h>
#elif defined(__SSE2__)
#include <emmintrin.h>
#endif
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "pipeline/core/error.h"

namespace recon {

SurfOptions SurfOptions::Paper() {
  SurfOptions o;
  o.pyramid = false;
  o.levels_per_octave = 1;
  o.pre_blur_sigma = 0.0;
  o.hessian_threshold = 8.0;
  o.octaves = 4;
  o.intervals = 4;
  o.initial_step = 2;
  o.max_interp_offset = 0.5;
  o.scale_dependent_weight = false;
  o.refine_iterations = 0;
  o.edge_ratio = 0.0;
  o.mirror_border = false;
  o.gradients_from_levels = false;
  return o;
}

void SurfOptions::Check() const {
  auto fail = [](const std::string& key, const std::string& what) { throw ConfigError(what, "surf." + key); };
  if (!(hessian_threshold >= 0.0) || !std::isfinite(hessian_threshold))
    fail("hessian_threshold", "must be finite and >= 0, got " + std::to_string(hessian_threshold));
  if (octaves < 1 || octaves > 8) fail("octaves", "must be in [1, 8], got " + std::to_string(octaves));
  if (intervals < 3 || intervals > 8) fail("intervals", "must be in [3, 8], got " + std::to_string(intervals));
  if (levels_per_octave < 1 || levels_per_octave > 4)
    fail("levels_per_octave", "must be in [1, 4], got " + std::to_string(levels_per_octave));
  if (!(pre_blur_sigma >= 0.0 && pre_blur_sigma <= 10.0))
    fail("pre_blur_sigma", "must be in [0, 10] px, got " + std::to_string(pre_blur_sigma));
  if (initial_step < 1 || initial_step > 8)
    fail("initial_step", "must be in [1, 8] px, got " + std::to_string(initial_step));
  if (!(max_interp_offset > 0.0 && max_interp_offset <= 2.0))
    fail("max_interp_offset", "must be in (0, 2] grid steps, got " + std::to_string(max_interp_offset));
  if (refine_iterations < 0 || refine_iterations > 10)
    fail("refine_iterations", "must be in [0, 10], got " + std::to_string(refine_iterations));
  if (!(edge_ratio == 0.0 || (edge_ratio >= 1.0 && std::isfinite(edge_ratio))))
    fail("edge_ratio", "must be 0 (off) or >= 1, got " + std::to_string(edge_ratio));
  if (max_keypoints < 0) fail("max_keypoints", "must be >= 0 (0 = no cap), got " + std::to_string(max_keypoints));
  if (grid_cols < 0) fail("grid_cols", "must be >= 0, got " + std::to_string(grid_cols));
  if (grid_rows < 0) fail("grid_rows", "must be >= 0, got " + std::to_string(grid_rows));
  if ((grid_cols > 1 || grid_rows > 1) && (grid_cols < 1 || grid_rows < 1))
    fail("grid_cols", "bucketing needs both grid_cols and grid_rows >= 1, got " + std::to_string(grid_cols) + " x " +
                          std::to_string(grid_rows));
  if (border_margin < 0 || border_margin > 64)
    fail("border_margin", "must be in [0, 64] px, got " + std::to_string(border_margin));
  if (threads < 1) fail("threads", "must be >= 1, got " + std::to_string(threads));
}

std::vector<int> SelectKeypoints(const std::vector<Keypoint>& kps, int width, int height, int max_keypoints,
                                 int grid_cols, int grid_rows, bool grid_fill) {
  const int n = static_cast<int>(kps.size());
  std::vector<int> order(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    const Keypoint& ka = kps[a];
    const Keypoint& kb = kps[b];
    if (ka.response != kb.response) return ka.response > kb.response;
    if (ka.y != kb.y) return ka.y < kb.y;
    if (ka.x != kb.x) return ka.x < kb.x;
    return a < b;
  });
  if (max_keypoints <= 0 || n <= max_keypoints) return order;
  const int cells = std::max(grid_cols, 1) * std::max(grid_rows, 1);
  if (cells <= 1 || width <= 0 || height <= 0) {
    order.resize(static_cast<size_t>(max_keypoints));
    return order;
  }
  const int quota = std::max(1, max_keypoints / cells);
  std::vector<int> per_cell(static_cast<size_t>(cells), 0);
  std::vector<char> keep(static_cast<size_t>(n), 0);
  int kept = 0;
  for (int idx : order) {
    const Keypoint& k = kps[idx];
    const int cx = std::clamp(static_cast<int>(k.x * grid_cols / width), 0, grid_cols - 1);
    const int cy = std::clamp(static_cast<int>(k.y * grid_rows / height), 0, grid_rows - 1);
    int& c = per_cell[static_cast<size_t>(cy * grid_cols + cx)];
    if (c < quota) {
      ++c;
      keep[idx] = 1;
      ++kept;
    }
  }
  if (grid_fill) {
    for (int idx : order) {
      if (kept >= max_keypoints) break;
      if (!keep[idx]) {
        keep[idx] = 1;
        ++kept;
      }
    }
  }
  std::vector<int> out;
  out.reserve(static_cast<size_t>(std::min(kept, max_keypoints)));
  for (int idx : order)
    if (keep[idx] && static_cast<int>(out.size()) < max_keypoints) out.push_back(idx);
  return out;
}

namespace {

// Integral image with a zero first row and column: at(y, x) = sum of pixels [0, x) x [0, y) of the
// image extended by `pad` mirrored pixels on every side (BORDER_REFLECT_101, as SIFT's Gaussian
// filtering does), so x and y run from -pad to size + pad; width and height are the image's own.
struct Integral {
  std::vector<int32_t> data;
  int width = 0, height = 0, stride = 0, pad = 0;  // stride = width + 2 pad + 1
  const int32_t* Row(int y) const { return data.data() + static_cast<size_t>(y + pad) * stride + pad; }
};

// Index of padded coordinate p (-pad .. n - 1 + pad) in an image of n pixels, mirrored about the
// first and last pixel (reflect-101); pad < n.
inline int Reflect101(int p, int n) { return p < 0 ? -p : (p >= n ? 2 * (n - 1) - p : p); }

void ComputeIntegral(const cv::Mat& gray, Integral* ii, int pad = 0) {
  pad = std::max(0, std::min(pad, std::min(gray.cols, gray.rows) - 1));
  ii->width = gray.cols;
  ii->height = gray.rows;
  ii->pad = pad;
  const int w = gray.cols + 2 * pad, h = gray.rows + 2 * pad;
  ii->stride = w + 1;
  ii->data.resize(static_cast<size_t>(ii->stride) * (h + 1));  // capacity reused across calls
  std::fill(ii->data.begin(), ii->data.begin() + ii->stride, 0);
  for (int y = 0; y < h; ++y) {
    const uint8_t* src = gray.ptr<uint8_t>(Reflect101(y - pad, gray.rows));
    const int32_t* prev = ii->data.data() + static_cast<size_t>(y) * ii->stride;
    int32_t* cur = ii->data.data() + static_cast<size_t>(y + 1) * ii->stride;
    int32_t run = 0;
    cur[0] = 0;
    for (int x = 0; x < pad; ++x) {
      run += src[pad - x];
      cur[x + 1] = prev[x + 1] + run;
    }
    const int32_t* prev_in = prev + pad;
    int32_t* cur_in = cur + pad;
    for (int x = 0; x < gray.cols; ++x) {
      run += src[x];
      cur_in[x + 1] = prev_in[x + 1] + run;
    }
    for (int x = gray.cols; x < gray.cols + pad; ++x) {
      run += src[2 * (gray.cols - 1) - x];
      cur[x + pad + 1] = prev[x + pad + 1] + run;
    }
  }
}

// Rounds to nearest (ties up) for values > -kRoundBias without a libm call.
constexpr int kRoundBias = 1 << 14;
inline int RoundToInt(float v) { return static_cast<int>(v + (0.5f + kRoundBias)) - kRoundBias; }

// Weight of Dxy in det = Dxx Dyy - (w Dxy)^2. The box Dxx (lobes l wide, 2 l - 1 tall) and Dxy
// (l x l quadrants, 1 px apart) respond to the quadratic patches a x^2 / 2 and b x y with
// moments that grow differently with l (0.94 : 1 at L = 9, 1.53 : 1 at L = 27); a constant w makes
// det prefer diagonal ridges at large scales. With scale_dependent_weight the paper's 0.9 at L = 9
// is scaled by the ratio of the two moments at L over that at 9, which keeps det(H) of a rotated
// quadratic patch invariant at every filter size.
double DxyWeight(int L, bool scale_dependent) {
  if (!scale_dependent) return 0.9;
  auto ratio = [](int size) {
    const int l = size / 3, half = (size - 1) / 2, lh = (l - 1) / 2;
    double mxx = 0.0;
    for (int x = -half; x <= half; ++x) mxx += (std::abs(x) <= lh ? -2.0 : 1.0) * x * x;
    mxx *= (2 * l - 1) * 0.5;
    const double sum_x = 0.5 * l * (l + 1);
    const double mxy = 4.0 * sum_x * sum_x;
    return mxx / mxy;
  };
  return 0.9 * ratio(L) / ratio(9);
}

// One Fast-Hessian layer: det(H) of box filter side L on the grid (r * step, c * step).
struct Layer {
  int L = 0;
  int step = 0;
  int rows = 0, cols = 0;
  int c_min = 0, c_max = -1, r_min = 0, r_max = -1;  // grid range where the filter fits
  float w2 = 0.81f;                                  // squared Dxy weight
  bool dense = false;  // det filled on the whole grid (else computed per sample when needed)
  std::vector<float> det;
  const float* Row(int r) const { return det.data() + static_cast<size_t>(r) * cols; }
};

// pad: mirrored pixels the integral image has beyond each border (Integral::pad).
void LayerGeometry(int L, int step, int width, int height, int pad, Layer* layer) {
  layer->L = L;
  layer->step = step;
  layer->cols = (width - 1) / step + 1;
  layer->rows = (height - 1) / step + 1;
  const int half = (L - 1) / 2;
  // Filter at pixel p covers [p - half, p + half]: needs p >= half - pad and p + half <= size - 1 + pad.
  const int lo = std::max(0, half - pad);
  layer->c_min = (lo + step - 1) / step;
  layer->r_min = (lo + step - 1) / step;
  layer->c_max = width - 1 + pad - half >= 0 ? std::min(layer->cols - 1, (width - 1 + pad - half) / step) : -1;
  layer->r_max = height - 1 + pad - half >= 0 ? std::min(layer->rows - 1, (height - 1 + pad - half) / step) : -1;
}

// kUnitStep: step 1, so the column loop reads contiguous integral entries and vectorises.
template <bool kUnitStep> void ComputeLayerImpl(const Integral& ii, float w2, Layer* layer) {
  const int L = layer->L, step = kUnitStep ? 1 : layer->step;
  const int l = L / 3;
  const int half = (L - 1) / 2;  // of the full lobe extent (3 l)
  const int lh = (l - 1) / 2;    // of the middle lobe
  const float inv_area = 1.f / static_cast<float>(L * L);
  for (int r = layer->r_min; r <= layer->r_max; ++r) {
    const int y = r * step;
    // Dxx: rows [y - l + 1, y + l - 1] -> integral rows y - l + 1, y + l.
    const int32_t* xr0 = ii.Row(y - l + 1);
    const int32_t* xr1 = ii.Row(y + l);
    // Dyy: integral rows y - half, y - lh, y + lh + 1, y + half + 1.
    const int32_t* yr0 = ii.Row(y - half);
    const int32_t* yr1 = ii.Row(y - lh);
    const int32_t* yr2 = ii.Row(y + lh + 1);
    const int32_t* yr3 = ii.Row(y + half + 1);
    // Dxy: integral rows y - l, y, y + 1, y + l + 1.
    const int32_t* dr0 = ii.Row(y - l);
    const int32_t* dr1 = ii.Row(y);
    const int32_t* dr2 = ii.Row(y + 1);
    const int32_t* dr3 = ii.Row(y + l + 1);
    float* out = layer->det.data() + static_cast<size_t>(r) * layer->cols;
    for (int c = layer->c_min; c <= layer->c_max; ++c) {
      const int x = c * step;
      // Dxx = outer box (L wide) - 3 * middle lobe.
      const int xa = x - half, xb = x - lh, xc = x + lh + 1, xd = x + half + 1;
      const int32_t outer_x = xr1[xd] - xr1[xa] - xr0[xd] + xr0[xa];
      const int32_t inner_x = xr1[xc] - xr1[xb] - xr0[xc] + xr0[xb];
      const int32_t dxx = outer_x - 3 * inner_x;
      const int ca = x - l + 1, cb = x + l;  // Dyy columns [x - l + 1, x + l - 1]
      const int32_t outer_y = yr3[cb] - yr3[ca] - yr0[cb] + yr0[ca];
      const int32_t inner_y = yr2[cb] - yr2[ca] - yr1[cb] + yr1[ca];
      const int32_t dyy = outer_y - 3 * inner_y;
      const int q0 = x - l, q1 = x, q2 = x + 1, q3 = x + l + 1;
      const int32_t tl = dr1[q1] - dr1[q0] - dr0[q1] + dr0[q0];
      const int32_t tr = dr1[q3] - dr1[q2] - dr0[q3] + dr0[q2];
      const int32_t bl = dr3[q1] - dr3[q0] - dr2[q1] + dr2[q0];
      const int32_t br = dr3[q3] - dr3[q2] - dr2[q3] + dr2[q2];
      const int32_t dxy = tl + br - tr - bl;
      const float fxx = static_cast<float>(dxx) * inv_area;
      const float fyy = static_cast<float>(dyy) * inv_area;
      const float fxy = static_cast<float>(dxy) * inv_area;
      out[c] = fxx * fyy - w2 * fxy * fxy;
    }
  }
}

void ComputeLayer(const Integral& ii, Layer* layer) {
  const float w2 = layer->w2;
  layer->dense = true;
  // Only the border where the filter does not fit is zeroed: the buffer keeps its capacity across
  // calls (no page faults), and the valid part is written below.
  layer->det.resize(static_cast<size_t>(layer->rows) * layer->cols);
  const bool any = layer->c_max >= layer->c_min && layer->r_max >= layer->r_min;
  for (int r = 0; r < layer->rows; ++r) {
    float* row = layer->det.data() + static_cast<size_t>(r) * layer->cols;
    if (!any || r < layer->r_min || r > layer->r_max) {
      std::fill(row, row + layer->cols, 0.f);
    } else {
      std::fill(row, row + layer->c_min, 0.f);
      std::fill(row + layer->c_max + 1, row + layer->cols, 0.f);
    }
  }
  if (!any) return;
  if (layer->step == 1)
    ComputeLayerImpl<true>(ii, w2, layer);
  else
    ComputeLayerImpl<false>(ii, w2, layer);
}

// Every other sample of a layer of the previous octave with the same filter side.
void SubsampleLayer(const Layer& fine, Layer* coarse) {
  coarse->dense = true;
  coarse->det.resize(static_cast<size_t>(coarse->rows) * coarse->cols);
  for (int r = 0; r < coarse->rows; ++r) {
    const float* src = fine.Row(2 * r);
    float* dst = coarse->det.data() + static_cast<size_t>(r) * coarse->cols;
    for (int c = 0; c < coarse->cols; ++c) dst[c] = src[2 * c];
  }
}

// Box-filter Hessian (Dxx, Dyy, Dxy, area-normalised) at pixel (x, y) for filter side L; the filter
// must lie inside the image (checked by the caller).
struct Hessian2 {
  float dxx, dyy, dxy;
};
Hessian2 BoxHessian(const Integral& ii, int x, int y, int L) {
  const int l = L / 3, half = (L - 1) / 2, lh = (l - 1) / 2;
  auto box = [&](int x0, int y0, int x1, int y1) {  // pixels [x0, x1) x [y0, y1)
    return ii.Row(y1)[x1] - ii.Row(y1)[x0] - ii.Row(y0)[x1] + ii.Row(y0)[x0];
  };
  const int32_t dxx = box(x - half, y - l + 1, x + half + 1, y + l) - 3 * box(x - lh, y - l + 1, x + lh + 1, y + l);
  const int32_t dyy = box(x - l + 1, y - half, x + l, y + half + 1) - 3 * box(x - l + 1, y - lh, x + l, y + lh + 1);
  const int32_t dxy = box(x - l, y - l, x, y) + box(x + 1, y + 1, x + l + 1, y + l + 1) -
                      box(x + 1, y - l, x + l + 1, y) - box(x - l, y + 1, x, y + l + 1);
  const float inv_area = 1.f / static_cast<float>(L * L);
  return {dxx * inv_area, dyy * inv_area, dxy * inv_area};
}

// det(H) of grid sample (r, c) of a layer: the same arithmetic as ComputeLayerImpl, so a sparse
// layer gives the values a dense one would.
float LayerDet(const Integral& ii, const Layer& layer, int r, int c) {
  if (layer.dense) return layer.Row(r)[c];
  const Hessian2 h = BoxHessian(ii, c * layer.step, r * layer.step, layer.L);
  return h.dxx * h.dyy - layer.w2 * h.dxy * h.dxy;
}

// det(H) in the 3 x 3 x 3 neighbourhood of sample (r, c) of layer i: v[k][dr + 1][dc + 1] for
// layers i - 1 + k.
struct Cube {
  float v[3][3][3];
};
void FillCubeLayer(const Integral& ii, const std::vector<Layer>& layers, int i, int k, int r, int c, Cube* q) {
  for (int dr = -1; dr <= 1; ++dr)
    for (int dc = -1; dc <= 1; ++dc) q->v[k][dr + 1][dc + 1] = LayerDet(ii, layers[i - 1 + k], r + dr, c + dc);
}
void FillCube(const Integral& ii, const std::vector<Layer>& layers, int i, int r, int c, Cube* q) {
  for (int k = 0; k < 3; ++k) FillCubeLayer(ii, layers, i, k, r, c, q);
}

// Whether the centre of the cube is a strict maximum of its 26 neighbours; an exact tie is won by
// the sample later in (layer, row, column) order, so a plateau of two equal samples still gives one
// keypoint. The middle layer is filled and tested first, the others only when it passes.
bool IsCubeMax(const Integral& ii, const std::vector<Layer>& layers, int i, int r, int c, Cube* q) {
  const float v = layers[i].Row(r)[c];
  for (int k : {1, 0, 2}) {
    FillCubeLayer(ii, layers, i, k, r, c, q);
    for (int cell = 0; cell < 9; ++cell) {
      const int order = k * 9 + cell;  // centre = 13
      if (order == 13) continue;
      const float p = q->v[k][cell / 3][cell % 3];
      if (!(order < 13 ? v >= p : v > p)) return false;
    }
  }
  return true;
}

// Quadratic interpolation of the det maximum at (r, c) of `mid` between `below` and `above`.
// Returns false when the fit is degenerate or moves further than max_offset.
bool Interpolate(const Cube& q, double max_offset, double offset_out[3], double* value_out) {
  // Rows of the cube indexed like the layer rows around column c = 1.
  const float* m0 = q.v[1][0];
  const float* m1 = q.v[1][1];
  const float* m2 = q.v[1][2];
  const float* b0 = q.v[0][0];
  const float* b1 = q.v[0][1];
  const float* b2 = q.v[0][2];
  const float* a0 = q.v[2][0];
  const float* a1 = q.v[2][1];
  const float* a2 = q.v[2][2];
  const int c = 1;
  const double v = m1[c];
  const double gx = 0.5 * (m1[c + 1] - m1[c - 1]);
  const double gy = 0.5 * (m2[c] - m0[c]);
  const double gs = 0.5 * (a1[c] - b1[c]);
  const double hxx = m1[c + 1] + m1[c - 1] - 2.0 * v;
  const double hyy = m2[c] + m0[c] - 2.0 * v;
  const double hss = a1[c] + b1[c] - 2.0 * v;
  const double hxy = 0.25 * (m2[c + 1] - m2[c - 1] - m0[c + 1] + m0[c - 1]);
  const double hxs = 0.25 * (a1[c + 1] - a1[c - 1] - b1[c + 1] + b1[c - 1]);
  const double hys = 0.25 * (a2[c] - a0[c] - b2[c] + b0[c]);
  // Solve H * off = -g by Cramer's rule (H symmetric 3x3).
  const double det = hxx * (hyy * hss - hys * hys) - hxy * (hxy * hss - hys * hxs) + hxs * (hxy * hys - hyy * hxs);
  if (!(std::abs(det) > 1e-12)) return false;
  const double inv = 1.0 / det;
  // Adjugate of the symmetric matrix.
  const double i00 = (hyy * hss - hys * hys), i01 = -(hxy * hss - hxs * hys), i02 = (hxy * hys - hxs * hyy);
  const double i11 = (hxx * hss - hxs * hxs), i12 = -(hxx * hys - hxs * hxy);
  const double i22 = (hxx * hyy - hxy * hxy);
  const double ox = -(i00 * gx + i01 * gy + i02 * gs) * inv;
  const double oy = -(i01 * gx + i11 * gy + i12 * gs) * inv;
  const double os = -(i02 * gx + i12 * gy + i22 * gs) * inv;
  if (!(std::abs(ox) <= max_offset && std::abs(oy) <= max_offset && std::abs(os) <= max_offset)) return false;
  offset_out[0] = ox;
  offset_out[1] = oy;
  offset_out[2] = os;
  *value_out = v + 0.5 * (gx * ox + gy * oy + gs * os);
  return true;
}

// Maxima of one octave's layers. `factor` maps the octave image's pixels to the input image's
// (1 for the paper's filter-growing scale space, 2^octave on the image pyramid).
void DetectOctave(const Integral& ii, const std::vector<Layer>& layers, const SurfOptions& opts, int octave,
                  double factor, double offset, int first_detect, std::vector<Keypoint>* out) {
  const float thr = static_cast<float>(opts.hessian_threshold);
  const float r = static_cast<float>(opts.edge_ratio);
  const float edge_limit = r > 0.f ? (r + 1.f) * (r + 1.f) / r : 0.f;  // trace^2 / det bound
  const int n = static_cast<int>(layers.size());
  for (int i = std::max(1, first_detect); i + 1 < n; ++i) {
    const Layer& m = layers[i];
    const Layer& a = layers[i + 1];
    // The largest filter (above) must fit (in the mirror-padded image) at the candidate and its
    // neighbours, and the candidate must be border_margin px inside the image.
    const int margin = (opts.border_margin + a.step - 1) / a.step;
    const int c0 = std::max(a.c_min + 1, margin), c1 = std::min(a.c_max - 1, a.cols - 1 - margin);
    const int r0 = std::max(a.r_min + 1, margin), r1 = std::min(a.r_max - 1, a.rows - 1 - margin);
    std::vector<uint8_t> pass(static_cast<size_t>(std::max(0, c1 + 2)));
    for (int r = r0; r <= r1; ++r) {
      const float* mr = m.Row(r);
      const float* mu = m.Row(r - 1);
      const float* md = m.Row(r + 1);
      // Branch-free pre-pass (vectorises): threshold and the 4 in-layer axis neighbours, with the
      // same tie rule as the full test below.
      for (int c = c0; c <= c1; ++c) {
        const float v = mr[c];
        pass[c] = static_cast<uint8_t>((v > thr) & (v >= mr[c - 1]) & (v > mr[c + 1]) & (v >= mu[c]) & (v > md[c]));
      }
      for (int c = c0; c <= c1; ++c) {
        if (c + 8 <= c1 + 2) {  // most samples fail the pre-test: skip 8 zero flags at once
          uint64_t flags;
          std::memcpy(&flags, &pass[c], 8);
          if (flags == 0) {
            c += 7;
            continue;
          }
        }
        if (!pass[c]) continue;
        Cube cube;
        if (!IsCubeMax(ii, layers, i, r, c, &cube)) continue;
        // Quadratic fit; while it points more than half a sample away, move there and refit
        // (Lowe 2004), at most refine_iterations times; then accept within max_interp_offset.
        double off[3], value = 0.0;
        int ci = c, ri = r, li = i;
        bool ok = false;
        for (int it = 0;; ++it) {
          if (it > 0) FillCube(ii, layers, li, ri, ci, &cube);
          if (!Interpolate(cube, 1e30, off, &value)) break;
          const double m_off = std::max({std::abs(off[0]), std::abs(off[1]), std::abs(off[2])});
          if (m_off <= 0.5) {
            ok = true;
            break;
          }
          if (it >= opts.refine_iterations) {
            ok = m_off <= opts.max_interp_offset;
            break;
          }
          const int nc = ci + (off[0] > 0.5 ? 1 : (off[0] < -0.5 ? -1 : 0));
          const int nr = ri + (off[1] > 0.5 ? 1 : (off[1] < -0.5 ? -1 : 0));
          const int nl = li + (off[2] > 0.5 ? 1 : (off[2] < -0.5 ? -1 : 0));
          if (nl < std::max(1, first_detect) || nl + 1 >= n) break;
          const Layer& top = layers[nl + 1];
          if (nc < std::max(top.c_min + 1, margin) || nc > std::min(top.c_max - 1, top.cols - 1 - margin) ||
              nr < std::max(top.r_min + 1, margin) || nr > std::min(top.r_max - 1, top.rows - 1 - margin))
            break;
          ci = nc, ri = nr, li = nl;
        }
        if (!ok || !(value > thr)) continue;
        const Layer& mm = layers[li];
        const double step = mm.step;
        const double L = mm.L + off[2] * (layers[li + 1].L - mm.L);
        const double s = 1.2 * L / 9.0 * factor;
        Keypoint kp;
        kp.x = static_cast<float>((ci + off[0]) * step * factor + offset);
        kp.y = static_cast<float>((ri + off[1]) * step * factor + offset);
        kp.size = static_cast<float>(2.0 * s);
        kp.angle_deg = -1.f;
        kp.response = static_cast<float>(value);
        kp.octave = static_cast<int16_t>(octave);
        const Hessian2 h = BoxHessian(ii, ci * mm.step, ri * mm.step, mm.L);
        const float trace = h.dxx + h.dyy;
        if (edge_limit > 0.f) {
          const float w = static_cast<float>(DxyWeight(mm.L, opts.scale_dependent_weight));
          const float det_h = h.dxx * h.dyy - w * w * h.dxy * h.dxy;
          if (!(det_h > 0.f) || trace * trace > edge_limit * det_h) continue;
        }
        kp.laplacian_sign = trace >= 0.f ? int8_t{1} : int8_t{-1};
        out->push_back(kp);
      }
    }
  }
}

// c ? a : b without a branch (the quadrant tests below are data dependent and were mispredicted
// often enough to cost a third of Orientation's time); the result is bit-identical to the branch.
inline float SelectFloat(bool c, float a, float b) {
  uint32_t ia, ib;
  std::memcpy(&ia, &a, 4);
  std::memcpy(&ib, &b, 4);
  const uint32_t m = 0u - static_cast<uint32_t>(c);
  const uint32_t r = (ia & m) | (ib & ~m);
  float out;
  std::memcpy(&out, &r, 4);
  return out;
}

// atan2 approximation in [0, 2 pi), max error about 1e-4 rad; only used to place samples in the
// sliding orientation window (the final angle uses std::atan2 of the summed vector).
inline float FastAtan2(float y, float x) {
  const float ax = std::abs(x), ay = std::abs(y);
  const float mx = std::max(ax, ay), mn = std::min(ax, ay);
  if (mx == 0.f) return 0.f;
  const float a = mn / mx;
  const float s = a * a;
  float r = ((-0.0464964749f * s + 0.15931422f) * s - 0.327622764f) * s * a + a;
  r = SelectFloat(ay > ax, 1.57079637f - r, r);
  r = SelectFloat(x < 0.f, 3.14159274f - r, r);
  r = SelectFloat(y < 0.f, 6.28318548f - r, r);
  return r;
}

// Haar wavelet pair of side 2 h + 1 centred on pixel (x, y): dx = right - left, dy = bottom - top
// (the centre row / column is skipped so the wavelet is symmetric about the pixel). Returns false
// (responses 0) when the box leaves the image.
inline bool Haar(const Integral& ii, int x, int y, int h, float* dx, float* dy) {
  if (x - h < 0 || y - h < 0 || x + h + 1 > ii.width || y + h + 1 > ii.height) {
    *dx = 0.f;
    *dy = 0.f;
    return false;
  }
  const int32_t* r0 = ii.Row(y - h);
  const int32_t* r1 = ii.Row(y);
  const int32_t* r2 = ii.Row(y + 1);
  const int32_t* r3 = ii.Row(y + h + 1);
  const int x0 = x - h, x1 = x, x2 = x + 1, x3 = x + h + 1;
  const int32_t left = r3[x1] - r3[x0] - r0[x1] + r0[x0];
  const int32_t right = r3[x3] - r3[x2] - r0[x3] + r0[x2];
  const int32_t top = r1[x3] - r1[x0] - r0[x3] + r0[x0];
  const int32_t bottom = r3[x3] - r3[x0] - r2[x3] + r2[x0];
  *dx = static_cast<float>(right - left);
  *dy = static_cast<float>(bottom - top);
  return true;
}

// Response samplers for orientation and descriptor: (x, y) in the sampler's own pixels ->
// (dx, dy); false (and no contribution) where the sample leaves the image.
// HaarSampler: the paper's Haar wavelets of side 2 h + 1 on the input image's integral, at the
// rounded position.
struct HaarSampler {
  const Integral& ii;
  int h;
  bool operator()(float x, float y, float* dx, float* dy) const {
    return Haar(ii, RoundToInt(x), RoundToInt(y), h, dx, dy);
  }
};

// Central-difference gradient (dx = I(x + 1) - I(x - 1), same in y; 0 on the border pixels) of one
// blurred pyramid level, interleaved (gx, gy) per pixel. Integers in -255..255, stored as float:
// the samplers read each value several times and the int -> float conversions were a large part
// of their time (the values, and so the descriptors, are the same as from int16 storage).
struct Gradient {
  int width = 0, height = 0;
  std::vector<float> g;
};
void ComputeGradient(const cv::Mat& level, Gradient* out) {
  out->width = level.cols;
  out->height = level.rows;
  out->g.resize(static_cast<size_t>(level.cols) * level.rows * 2);  // capacity reused across calls
  std::fill(out->g.begin(), out->g.begin() + level.cols * 2, 0.f);
  std::fill(out->g.end() - level.cols * 2, out->g.end(), 0.f);
  for (int y = 1; y + 1 < level.rows; ++y) {
    const uint8_t* up = level.ptr<uint8_t>(y - 1);
    const uint8_t* row = level.ptr<uint8_t>(y);
    const uint8_t* down = level.ptr<uint8_t>(y + 1);
    float* g = out->g.data() + static_cast<size_t>(y) * level.cols * 2;
    g[0] = g[1] = g[2 * level.cols - 2] = g[2 * level.cols - 1] = 0.f;
    for (int x = 1; x + 1 < level.cols; ++x) {
      g[2 * x] = static_cast<float>(row[x + 1] - row[x - 1]);
      g[2 * x + 1] = static_cast<float>(down[x] - up[x]);
    }
  }
}

// The four gradient taps around (x, y) (level px) and their bilinear weights; false outside the
// level (x, y in [0, size - 1)).
struct GradientTaps {
  const float* p;  // (gx, gy) at (x0, y0), then at (x0 + 1, y0)
  const float* q;  // the same one row down
  float w00, w01, w10, w11;
};
inline bool TapsAt(const Gradient& grad, float x, float y, GradientTaps* t) {
  if (!(x >= 0.f && y >= 0.f && x < grad.width - 1 && y < grad.height - 1)) return false;
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const float fx = x - x0, fy = y - y0;
  t->p = grad.g.data() + (static_cast<size_t>(y0) * grad.width + x0) * 2;
  t->q = t->p + static_cast<size_t>(grad.width) * 2;
  t->w00 = (1.f - fx) * (1.f - fy), t->w01 = fx * (1.f - fy), t->w10 = (1.f - fx) * fy, t->w11 = fx * fy;
  return true;
}

// GradientSampler: the level's gradient, bilinearly interpolated at the exact position (level px).
struct GradientSampler {
  const Gradient& grad;
  bool operator()(float x, float y, float* dx, float* dy) const {
    GradientTaps t;
    if (!TapsAt(grad, x, y, &t)) return false;
    *dx = t.w00 * t.p[0] + t.w01 * t.p[2] + t.w10 * t.q[0] + t.w11 * t.q[2];
    *dy = t.w00 * t.p[1] + t.w01 * t.p[3] + t.w10 * t.q[1] + t.w11 * t.q[3];
    return true;
  }
};

struct OrientationTables {
  std::array<int8_t, 109> di{}, dj{};
  std::array<float, 109> weight{};
  int count = 0;
  OrientationTables() {
    for (int j = -6; j <= 6; ++j)
      for (int i = -6; i <= 6; ++i)
        if (i * i + j * j < 36) {
          di[count] = static_cast<int8_t>(i);
          dj[count] = static_cast<int8_t>(j);
          weight[count] = static_cast<float>(std::exp(-(i * i + j * j) / (2.0 * 2.0 * 2.0)));  // sigma 2 s
          ++count;
        }
  }
};

// Sampling layout of the descriptor window along one axis (the same for rows and columns): sample k
// sits at t[k] s from the keypoint and adds to up to two of the 4 sub-regions, q[k][0 .. count - 1],
// with separable weights w[k][.]; sub_weight[qv * 4 + qu] scales sub-region (qv, qu) at the end.
//  - paper (Bay et al.): 20 samples, t = -9.5 .. 9.5, sub-region k / 5, weight the Gaussian
//    sigma 3.3 s about the keypoint (separable: g(t_u) g(t_v)); sub-region weights 1.
//  - M-SURF (Agrawal, Konolige, Blas, ECCV 2008): 24 samples, t = -11.5 .. 11.5; sub-region q
//    (centre -7.5 + 5 q) takes the 9 samples within 4.5 s of its centre (neighbours overlap by 2 s
//    each side), weighted by a Gaussian sigma 2.5 s about the sub-region centre; the sub-region
//    vectors are weighted by a Gaussian sigma 1.5 (sub-region units) about the window centre.
//    A sample moving across a sub-region border then changes the descriptor smoothly.
struct DescriptorLayout {
  int n = 0;
  std::array<float, 24> t{};
  std::array<std::array<int8_t, 2>, 24> q{};
  std::array<std::array<float, 2>, 24> w{};
  std::array<int8_t, 24> count{};
  std::array<float, 16> sub_weight{};
  explicit DescriptorLayout(bool msurf) {
    n = msurf ? 24 : 20;
    for (int k = 0; k < n; ++k) {
      t[k] = static_cast<float>(k - (n - 1) * 0.5);
      count[k] = 0;
      for (int qi = 0; qi < 4; ++qi) {
        if (msurf) {
          const double d = t[k] - (-7.5 + 5.0 * qi);
          if (std::abs(d) > 4.5) continue;
          w[k][count[k]] = static_cast<float>(std::exp(-d * d / (2.0 * 2.5 * 2.5)));
        } else {
          if (k / 5 != qi) continue;
          w[k][count[k]] = static_cast<float>(std::exp(-double(t[k]) * t[k] / (2.0 * 3.3 * 3.3)));
        }
        q[k][count[k]++] = static_cast<int8_t>(qi);
      }
    }
    for (int qv = 0; qv < 4; ++qv)
      for (int qu = 0; qu < 4; ++qu) {
        const double d2 = (qu - 1.5) * (qu - 1.5) + (qv - 1.5) * (qv - 1.5);
        sub_weight[qv * 4 + qu] = msurf ? static_cast<float>(std::exp(-d2 / (2.0 * 1.5 * 1.5))) : 1.f;
      }
  }
};

const OrientationTables& OrientTab() {
  static const OrientationTables t;
  return t;
}
const DescriptorLayout& DescLayout(bool msurf) {
  static const DescriptorLayout paper(false), m(true);
  return msurf ? m : paper;
}

// Responses binned by angle (5-degree bins); the 60-degree window slides in 5-degree steps
// (as OpenSURF / OpenCV do), 72 positions, wrapping around.
constexpr int kOrientBins = 72, kOrientWindowBins = 12;
using OrientationBins = std::array<double, kOrientBins>;

// The direction (degrees, [0, 360)) of the summed responses in the window of largest magnitude.
float DominantOrientation(const OrientationBins& bx, const OrientationBins& by) {
  double sx = 0.0, sy = 0.0;
  for (int b = 0; b < kOrientWindowBins; ++b) {
    sx += bx[b];
    sy += by[b];
  }
  double best = -1.0, best_x = 0.0, best_y = 0.0;
  for (int start = 0; start < kOrientBins; ++start) {
    const double mag = sx * sx + sy * sy;
    if (mag > best) {
      best = mag;
      best_x = sx;
      best_y = sy;
    }
    const int add = (start + kOrientWindowBins) % kOrientBins;
    sx += bx[add] - bx[start];
    sy += by[add] - by[start];
  }
  double deg = std::atan2(best_y, best_x) * (180.0 / M_PI);
  if (deg < 0.0) deg += 360.0;
  if (deg >= 360.0) deg -= 360.0;
  return static_cast<float>(deg);
}

// Orientation of the dominant 60-degree window of Gaussian-weighted responses, degrees [0, 360).
// (cx, cy) and s: the keypoint's position and scale in the sampler's pixels.
template <class Sampler> float Orientation(const Sampler& sample, float cx, float cy, float s) {
  const OrientationTables& t = OrientTab();
  constexpr int kBins = kOrientBins;
  OrientationBins bx{}, by{};
  int n = 0;
  for (int k = 0; k < t.count; ++k) {
    float dx, dy;
    if (!sample(cx + t.di[k] * s, cy + t.dj[k] * s, &dx, &dy)) continue;
    if (dx == 0.f && dy == 0.f) continue;
    const float gx = t.weight[k] * dx, gy = t.weight[k] * dy;
    const int bin = std::min(kBins - 1, static_cast<int>(FastAtan2(gy, gx) * (kBins / 6.28318548f)));
    bx[bin] += gx;
    by[bin] += gy;
    ++n;
  }
  return n == 0 ? 0.f : DominantOrientation(bx, by);
}

#if defined(__AVX2__) && defined(__FMA__)
// Orientation<GradientSampler> eight samples at a time: positions, bilinear taps (gathered),
// weights and FastAtan2's bin in AVX2 registers, with the scalar code's arithmetic operation for
// operation (the same fused multiply-adds as the compiler emits for it under -ffp-contract=fast,
// the same division and truncations), so every sample's (gx, gy, bin) is bit-identical; the bins
// are then summed in sample order as there (the fr1/rpy .feat files are unchanged by it).
// features_surf_test OrientationSimdMatchesScalar holds the two equal: a compiler that contracts
// the scalar expressions differently fails it.
float OrientationAvx2(const Gradient& grad, float cx, float cy, float s) {
  const OrientationTables& t = OrientTab();
  constexpr int kBins = kOrientBins;
  constexpr int kPadded = (109 + 7) / 8 * 8;
  struct Tables {
    alignas(32) float di[kPadded], dj[kPadded], weight[kPadded];
  };
  static const Tables tab = [&] {
    Tables r{};
    for (int k = 0; k < kPadded; ++k) {
      r.di[k] = k < t.count ? static_cast<float>(t.di[k]) : 1e9f;  // padding lanes fall outside
      r.dj[k] = k < t.count ? static_cast<float>(t.dj[k]) : 1e9f;
      r.weight[k] = k < t.count ? t.weight[k] : 0.f;
    }
    return r;
  }();
  OrientationBins bx{}, by{};
  int n = 0;
  const __m256 vcx = _mm256_set1_ps(cx), vcy = _mm256_set1_ps(cy), vs = _mm256_set1_ps(s);
  const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.f);
  const __m256 xmax = _mm256_set1_ps(static_cast<float>(grad.width - 1)),
               ymax = _mm256_set1_ps(static_cast<float>(grad.height - 1));
  const __m256 abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fffffff));
  const __m256i vw2 = _mm256_set1_epi32(2 * grad.width);
  const float* g = grad.g.data();
  alignas(32) float gxs[8], gys[8];
  alignas(32) int bins[8];
  for (int k0 = 0; k0 < t.count; k0 += 8) {
    __m256 x = _mm256_fmadd_ps(_mm256_load_ps(tab.di + k0), vs, vcx);
    __m256 y = _mm256_fmadd_ps(_mm256_load_ps(tab.dj + k0), vs, vcy);
    const __m256 inside =
        _mm256_and_ps(_mm256_and_ps(_mm256_cmp_ps(x, zero, _CMP_GE_OQ), _mm256_cmp_ps(y, zero, _CMP_GE_OQ)),
                      _mm256_and_ps(_mm256_cmp_ps(x, xmax, _CMP_LT_OQ), _mm256_cmp_ps(y, ymax, _CMP_LT_OQ)));
    int valid = _mm256_movemask_ps(inside);
    if (!valid) continue;
    x = _mm256_and_ps(x, inside);  // outside lanes read pixel (0, 0), then are ignored
    y = _mm256_and_ps(y, inside);
    const __m256i x0 = _mm256_cvttps_epi32(x), y0 = _mm256_cvttps_epi32(y);
    const __m256 fx = _mm256_sub_ps(x, _mm256_cvtepi32_ps(x0)), fy = _mm256_sub_ps(y, _mm256_cvtepi32_ps(y0));
    const __m256i pi = _mm256_add_epi32(_mm256_mullo_epi32(y0, vw2), _mm256_add_epi32(x0, x0));
    const __m256i qi = _mm256_add_epi32(pi, vw2);
    const __m256 p0 = _mm256_i32gather_ps(g, pi, 4), p1 = _mm256_i32gather_ps(g + 1, pi, 4);
    const __m256 p2 = _mm256_i32gather_ps(g + 2, pi, 4), p3 = _mm256_i32gather_ps(g + 3, pi, 4);
    const __m256 q0 = _mm256_i32gather_ps(g, qi, 4), q1 = _mm256_i32gather_ps(g + 1, qi, 4);
    const __m256 q2 = _mm256_i32gather_ps(g + 2, qi, 4), q3 = _mm256_i32gather_ps(g + 3, qi, 4);
    const __m256 omx = _mm256_sub_ps(one, fx), omy = _mm256_sub_ps(one, fy);
    const __m256 w00 = _mm256_mul_ps(omx, omy), w01 = _mm256_mul_ps(fx, omy);
    const __m256 w10 = _mm256_mul_ps(omx, fy), w11 = _mm256_mul_ps(fx, fy);
    const __m256 dx =
        _mm256_fmadd_ps(w11, q2, _mm256_fmadd_ps(w10, q0, _mm256_fmadd_ps(w00, p0, _mm256_mul_ps(w01, p2))));
    const __m256 dy =
        _mm256_fmadd_ps(w11, q3, _mm256_fmadd_ps(w10, q1, _mm256_fmadd_ps(w00, p1, _mm256_mul_ps(w01, p3))));
    const __m256 both_zero = _mm256_and_ps(_mm256_cmp_ps(dx, zero, _CMP_EQ_OQ), _mm256_cmp_ps(dy, zero, _CMP_EQ_OQ));
    valid &= ~_mm256_movemask_ps(both_zero);
    if (!valid) continue;
    const __m256 wt = _mm256_load_ps(tab.weight + k0);
    const __m256 gx = _mm256_mul_ps(wt, dx), gy = _mm256_mul_ps(wt, dy);
    // FastAtan2(gy, gx), then the bin.
    const __m256 ax = _mm256_and_ps(gx, abs_mask), ay = _mm256_and_ps(gy, abs_mask);
    const __m256 mx = _mm256_max_ps(ax, ay), mn = _mm256_min_ps(ax, ay);
    const __m256 a = _mm256_div_ps(mn, mx);
    const __m256 s2 = _mm256_mul_ps(a, a);
    const __m256 t1 = _mm256_fmadd_ps(_mm256_set1_ps(-0.0464964749f), s2, _mm256_set1_ps(0.15931422f));
    const __m256 t2 = _mm256_fmadd_ps(t1, s2, _mm256_set1_ps(-0.327622764f));
    __m256 r = _mm256_fmadd_ps(_mm256_mul_ps(s2, t2), a, a);
    r = _mm256_blendv_ps(r, _mm256_sub_ps(_mm256_set1_ps(1.57079637f), r), _mm256_cmp_ps(ay, ax, _CMP_GT_OQ));
    r = _mm256_blendv_ps(r, _mm256_sub_ps(_mm256_set1_ps(3.14159274f), r), _mm256_cmp_ps(gx, zero, _CMP_LT_OQ));
    r = _mm256_blendv_ps(r, _mm256_sub_ps(_mm256_set1_ps(6.28318548f), r), _mm256_cmp_ps(gy, zero, _CMP_LT_OQ));
    r = _mm256_andnot_ps(_mm256_cmp_ps(mx, zero, _CMP_EQ_OQ), r);  // FastAtan2(0, 0) = 0
    const __m256i bin = _mm256_min_epi32(_mm256_set1_epi32(kBins - 1),
                                         _mm256_cvttps_epi32(_mm256_mul_ps(r, _mm256_set1_ps(kBins / 6.28318548f))));
    _mm256_store_ps(gxs, gx);
    _mm256_store_ps(gys, gy);
    _mm256_store_si256(reinterpret_cast<__m256i*>(bins), bin);
    for (int l = 0; l < 8; ++l) {
      if (!(valid >> l & 1)) continue;
      bx[bins[l]] += gxs[l];
      by[bins[l]] += gys[l];
      ++n;
    }
  }
  return n == 0 ? 0.f : DominantOrientation(bx, by);
}
#endif

// a * b + c, fused (rounded once) where the target has FMA instructions: what the compiler makes
// of the plain expression under -ffp-contract=fast there, and the plain expression elsewhere (a
// software fma would be slow).
inline float MulAdd(float a, float b, float c) {
#if defined(__FMA__)
  return std::fma(a, b, c);
#else
  return a * b + c;
#endif
}

// GradientSampler's bilinear interpolation with the fused multiply-adds written out, in the order
// this compiler chose for the descriptor's generic loop (see DescriptorFromLevel).
inline bool SampleGradientFma(const Gradient& grad, float x, float y, float* dx, float* dy) {
  GradientTaps t;
  if (!TapsAt(grad, x, y, &t)) return false;
  *dx = MulAdd(t.w11, t.q[2], MulAdd(t.w10, t.q[0], MulAdd(t.w01, t.p[2], t.w00 * t.p[0])));
  *dy = MulAdd(t.w11, t.q[3], MulAdd(t.w10, t.q[1], MulAdd(t.w01, t.p[3], t.w00 * t.p[1])));
  return true;
}

// Orientation on a pyramid level's gradient: eight samples at a time where AVX2 and FMA are there.
inline float OrientationFromLevel(const Gradient& grad, float cx, float cy, float s) {
#if defined(__AVX2__) && defined(__FMA__)
  return OrientationAvx2(grad, cx, cy, s);
#else
  return Orientation(GradientSampler{grad}, cx, cy, s);
#endif
}

// cos, sin of the keypoint's orientation (1, 0 upright or without one): the descriptor window's.
inline void WindowRotation(const Keypoint& kp, bool upright, float* co, float* si) {
  *co = 1.f;
  *si = 0.f;
  if (upright || kp.angle_deg < 0.f) return;
  const double a = kp.angle_deg * (M_PI / 180.0);
  *co = static_cast<float>(std::cos(a));
  *si = static_cast<float>(std::sin(a));
}

// The summed sub-region vectors out[0 .. dim - 1] (per values each) scaled by the layout's
// sub-region weights, then to unit length.
void NormaliseDescriptor(const DescriptorLayout& t, int per, int dim, float* out) {
  for (int r = 0; r < 16; ++r)
    for (int i = 0; i < per; ++i) out[r * per + i] *= t.sub_weight[r];
  double norm2 = 0.0;
  for (int i = 0; i < dim; ++i) norm2 += static_cast<double>(out[i]) * out[i];
  if (norm2 > 0.0) {
    const float inv = static_cast<float>(1.0 / std::sqrt(norm2));
    for (int i = 0; i < dim; ++i) out[i] *= inv;
  }
}

// SURF descriptor of one keypoint into out[0 .. 63] (or 127 when extended), unit length.
// (cx, cy) and s as for Orientation.
template <class Sampler>
void Descriptor(const Sampler& sample, float cx, float cy, float s, const Keypoint& kp, bool upright, bool extended,
                bool msurf, float* out) {
  const DescriptorLayout& t = DescLayout(msurf);
  float co, si;
  WindowRotation(kp, upright, &co, &si);
  const int dim = extended ? 128 : 64;
  const int per = extended ? 8 : 4;  // values per sub-region
  std::fill(out, out + dim, 0.f);
  // Step along a window row (u) and a window column (v), image pixels.
  const float ux = s * co, uy = s * si;
  const float vx = -s * si, vy = s * co;
  const float t0 = t.t[0];
  for (int k = 0; k < t.n; ++k) {
    const float v = t.t[k];
    const float row_x = cx + v * vx + t0 * ux;
    const float row_y = cy + v * vy + t0 * uy;
    for (int m = 0; m < t.n; ++m) {
      float rx, ry;
      if (!sample(row_x + m * ux, row_y + m * uy, &rx, &ry)) continue;
      const float dx0 = rx * co + ry * si;
      const float dy0 = -rx * si + ry * co;
      for (int a = 0; a < t.count[k]; ++a)
        for (int b = 0; b < t.count[m]; ++b) {
          const float w = t.w[k][a] * t.w[m][b];
          const float dx = w * dx0, dy = w * dy0;
          float* d = out + (t.q[k][a] * 4 + t.q[m][b]) * per;
          if (!extended) {
            d[0] += dx;
            d[1] += dy;
            d[2] += std::abs(dx);
            d[3] += std::abs(dy);
          } else {  // (sum, sum of abs) of dx for dy < 0, then dy >= 0; the same for dy by dx's sign
            float* ex = d + (dy < 0.f ? 0 : 2);
            float* ey = d + (dx < 0.f ? 4 : 6);
            ex[0] += dx;
            ex[1] += std::abs(dx);
            ey[0] += dy;
            ey[1] += std::abs(dy);
          }
        }
    }
  }
  NormaliseDescriptor(t, per, dim, out);
}

// Descriptor on a pyramid level's gradient. The paper's layout (not extended, not M-SURF) takes a
// faster path: sample (k, m) adds to sub-region (k / 5, m / 5) only, so each band of 5 window rows
// sums its 4 sub-regions in registers, in the generic loop's order, instead of through memory
// (every sample's add waited for the previous sample's store). Its sample arithmetic is spelled
// out with MulAdd as this compiler contracted the generic loop, so the descriptors are
// bit-identical to Descriptor's (the fr1/rpy .feat files are unchanged).
void DescriptorFromLevel(const Gradient& grad, float cx, float cy, float s, const Keypoint& kp, bool upright,
                         bool extended, bool msurf, float* out) {
#if defined(__SSE2__)
  if (!extended && !msurf) {
    const DescriptorLayout& t = DescLayout(false);
    float co, si;
    WindowRotation(kp, upright, &co, &si);
    const float ux = s * co, uy = s * si;
    const float vx = -s * si, vy = s * co;
    const float t0 = t.t[0];
    for (int band = 0; band < 4; ++band) {
      __m128 acc[4] = {_mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps()};
      for (int k = 5 * band; k < 5 * band + 5; ++k) {
        const float v = t.t[k];
        const float row_x = cx + v * vx + t0 * ux;
        const float row_y = cy + v * vy + t0 * uy;
#pragma GCC unroll 4
        for (int qu = 0; qu < 4; ++qu) {
          for (int m = 5 * qu; m < 5 * qu + 5; ++m) {
            float rx, ry;
            if (!SampleGradientFma(grad, MulAdd(static_cast<float>(m), ux, row_x),
                                   MulAdd(static_cast<float>(m), uy, row_y), &rx, &ry))
              continue;
            const float dx0 = MulAdd(ry, si, rx * co);
            const float dy0 = MulAdd(ry, co, -rx * si);
            const float w = t.w[k][0] * t.w[m][0];
            const float dx = w * dx0, dy = w * dy0;
            acc[qu] = _mm_add_ps(acc[qu], _mm_setr_ps(dx, dy, std::abs(dx), std::abs(dy)));
          }
        }
      }
      for (int qu = 0; qu < 4; ++qu) _mm_storeu_ps(out + (band * 4 + qu) * 4, acc[qu]);
    }
    NormaliseDescriptor(t, 4, 64, out);
    return;
  }
#endif
  Descriptor(GradientSampler{grad}, cx, cy, s, kp, upright, extended, msurf, out);
}

cv::Mat ToGray8(const cv::Mat& image) {
  if (image.type() == CV_8UC1) return image;
  cv::Mat gray;
  if (image.type() == CV_8UC3) {
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  } else if (image.type() == CV_8UC4) {
    cv::cvtColor(image, gray, cv::COLOR_BGRA2GRAY);
  } else {
    throw InputError("image",
                     "SURF expects an 8-bit grey, BGR or BGRA image, got OpenCV type " + std::to_string(image.type()));
  }
  return gray;
}

// Per-thread buffers kept between calls: large fresh allocations cost page faults that were a
// third of the run time.
struct Workspace {
  Integral ii, lii;
  std::vector<Layer> layers, prev;
  std::vector<Gradient> grads;  // per pyramid level
};
Workspace& ThreadWorkspace() {
  thread_local Workspace ws;
  return ws;
}

// The pyramid levels keypoints were found on: input pixel = map_scale * level pixel + map_offset.
struct PyramidLevels {
  std::vector<cv::Mat> levels;  // blurred
  std::vector<double> map_scale, map_offset;
};

// Detection on the image pyramid (opts.pyramid): candidates of every level into *candidates,
// the levels into *pyr. ws.ii holds the input's integral when DetectSurf computed it.
void DetectOnPyramid(const cv::Mat& gray, const SurfOptions& opts, Workspace& ws, PyramidLevels* pyr,
                     std::vector<Keypoint>* candidates) {
  Integral& ii = ws.ii;
  std::vector<cv::Mat>& levels = pyr->levels;
  std::vector<double>& map_scale = pyr->map_scale;
  std::vector<double>& map_offset = pyr->map_offset;
  // Levels j = 0, 1, ...: the image reduced by 2^(-j / levels_per_octave), each blurred to
  // pre_blur_sigma of its own pixels, so the box filters see the same relative smoothing at
  // every level. Level pixel x maps to input pixel (x + 0.5) * f - 0.5, f = input / level size.
  const int per = opts.levels_per_octave;
  // (base must not share gray's buffer when blurred: gray may be the caller's image.)
  cv::Mat base;
  const double target = opts.pre_blur_sigma;
  if (target > 0.0)
    cv::GaussianBlur(gray, base, cv::Size(0, 0), target);
  else
    base = gray;
  Integral& lii = ws.lii;
  const std::vector<int> sides = per == 1 ? std::vector<int>{9, 15, 21, 27} : std::vector<int>{9, 15, 21};
  const int pad = opts.mirror_border ? (sides.back() - 1) / 2 + 1 : 0;
  for (int j = 0; j < opts.octaves * per; ++j) {
    cv::Mat level;
    double a = 1.0, b = 0.0;
    if (j == 0) {
      level = base;
    } else if (j >= per) {
      cv::pyrDown(levels[j - per], level);  // level pixel x sits on pixel 2 x of the finer level
      a = 2.0 * map_scale[j - per];
      b = map_offset[j - per];
      const double have = 0.5 * std::sqrt(target * target + 1.0);
      if (target > have) cv::GaussianBlur(level, level, cv::Size(0, 0), std::sqrt(target * target - have * have));
    } else {
      const double f = std::pow(2.0, -static_cast<double>(j) / per);
      cv::resize(base, level,
                 cv::Size(static_cast<int>(std::lround(gray.cols * f)), static_cast<int>(std::lround(gray.rows * f))),
                 0, 0, cv::INTER_LINEAR);
      const double have = target * f;
      if (target > have) cv::GaussianBlur(level, level, cv::Size(0, 0), std::sqrt(target * target - have * have));
      a = static_cast<double>(gray.cols) / level.cols;  // cv::resize maps pixel centres
      b = 0.5 * a - 0.5;
    }
    levels.push_back(level);
    map_scale.push_back(a);
    map_offset.push_back(b);
    const int largest = sides.back();
    if (level.cols < largest + 2 * opts.initial_step + 2 || level.rows < largest + 2 * opts.initial_step + 2) break;
    const Integral* src = &ii;
    if (j > 0 || target > 0.0 || pad > 0) {
      ComputeIntegral(level, &lii, pad);
      src = &lii;
    }
    std::vector<Layer>& layers = ws.layers;
    layers.resize(sides.size());
    for (size_t i = 0; i < sides.size(); ++i) {
      LayerGeometry(sides[i], opts.initial_step, level.cols, level.rows, src->pad, &layers[i]);
      layers[i].w2 = static_cast<float>(std::pow(DxyWeight(sides[i], opts.scale_dependent_weight), 2));
      layers[i].dense = false;
      // The outer layers only serve the 3 x 3 x 3 test and fit of the few candidates that pass
      // the in-layer pre-test: computed there (LayerDet), not on the whole grid.
      if (i > 0 && i + 1 < sides.size()) ComputeLayer(*src, &layers[i]);
    }
    DetectOctave(*src, layers, opts, j, a, b, 1, candidates);
  }
}

// Detection in the paper's scale space: box filters of growing size on the input's integral
// (ws.ii), a coarser octave reusing the finer one's layers where their filter sizes agree.
void DetectOnScaleSpace(const cv::Mat& gray, const SurfOptions& opts, Workspace& ws,
                        std::vector<Keypoint>* candidates) {
  Integral& ii = ws.ii;
  std::vector<Layer>& prev = ws.prev;
  std::vector<Layer>& layers = ws.layers;
  const Integral* src = &ii;
  if (opts.mirror_border) {  // pad by half the largest filter
    ComputeIntegral(gray, &ws.lii, (3 * ((1 << opts.octaves) * opts.intervals + 1) - 1) / 2 + 1);
    src = &ws.lii;
  }
  for (int o = 0; o < opts.octaves; ++o) {
    const int step = opts.initial_step << o;
    if ((gray.cols - 1) / step < 3 || (gray.rows - 1) / step < 3) break;
    layers.resize(static_cast<size_t>(opts.intervals));
    for (int i = 0; i < opts.intervals; ++i) {
      const int L = 3 * ((1 << (o + 1)) * (i + 1) + 1);
      LayerGeometry(L, step, gray.cols, gray.rows, src->pad, &layers[i]);
      layers[i].w2 = static_cast<float>(std::pow(DxyWeight(L, opts.scale_dependent_weight), 2));
      const int fine = 2 * i + 1;  // same L in the previous octave
      if (o > 0 && fine < opts.intervals && prev[fine].L == L)
        SubsampleLayer(prev[fine], &layers[i]);
      else
        ComputeLayer(*src, &layers[i]);
    }
    DetectOctave(*src, layers, opts, o, 1.0, 0.0, 1, candidates);
    std::swap(prev, layers);
  }
}

// Orientation and descriptor of every keypoint in fs (rows of fs->descriptors, already sized):
// from the pyramid levels' gradients, or from Haar responses on the input's integral (ws.ii).
void DescribeKeypoints(const SurfOptions& opts, const PyramidLevels& pyr, Workspace& ws, FeatureSet* fs_out) {
  FeatureSet& fs = *fs_out;
  Integral& ii = ws.ii;
  const std::vector<cv::Mat>& levels = pyr.levels;
  const std::vector<double>& map_scale = pyr.map_scale;
  const std::vector<double>& map_offset = pyr.map_offset;
  const int n = static_cast<int>(fs.keypoints.size());
  const bool upright = opts.upright;
  const bool extended = opts.extended;
  const bool from_levels = opts.pyramid && opts.gradients_from_levels;
  std::vector<Gradient>& grads = ws.grads;
  if (from_levels) {  // gradients of the levels that have keypoints (serially: deterministic)
    grads.resize(levels.size());
    std::vector<char> used(levels.size(), 0);
    for (const Keypoint& kp : fs.keypoints) used[static_cast<size_t>(kp.octave)] = 1;
    for (size_t j = 0; j < levels.size(); ++j)
      if (used[j]) ComputeGradient(levels[j], &grads[j]);
  }
  // Visited by level, then row: neighbouring keypoints read the same gradient / integral rows
  // (cache), the results do not depend on the order.
  std::vector<int> visit(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) visit[i] = i;
  std::sort(visit.begin(), visit.end(), [&](int p, int q) {
    const Keypoint &kp = fs.keypoints[p], &kq = fs.keypoints[q];
    if (kp.octave != kq.octave) return kp.octave < kq.octave;
    if (kp.y != kq.y) return kp.y < kq.y;
    return p < q;
  });
#pragma omp parallel for num_threads(opts.threads) schedule(dynamic, 16) if (opts.threads > 1)
  for (int v = 0; v < n; ++v) {
    const int i = visit[v];
    Keypoint& kp = fs.keypoints[i];
    float* desc = fs.descriptors.ptr<float>(i);
    const float s = kp.size * 0.5f;
    if (from_levels) {
      const size_t j = static_cast<size_t>(kp.octave);
      const float a = static_cast<float>(map_scale[j]), b = static_cast<float>(map_offset[j]);
      const float cx = (kp.x - b) / a, cy = (kp.y - b) / a, sl = s / a;
      kp.angle_deg = upright ? -1.f : OrientationFromLevel(grads[j], cx, cy, sl);
      DescriptorFromLevel(grads[j], cx, cy, sl, kp, upright, extended, opts.msurf, desc);
    } else {
      kp.angle_deg =
          upright ? -1.f : Orientation(HaarSampler{ii, std::max(1, RoundToInt(2.f * s))}, kp.x, kp.y, s);  // ~4 s
      Descriptor(HaarSampler{ii, std::max(1, RoundToInt(s))}, kp.x, kp.y, s, kp, upright, extended, opts.msurf,
                 desc);  // ~2 s
    }
  }
}

}  // namespace

std::vector<float> SurfOrientationsForTest(const cv::Mat& level, const std::vector<cv::Vec3f>& at, bool simd) {
  RECON_CHECK(level.type() == CV_8UC1);
  Gradient grad;
  ComputeGradient(level, &grad);
  std::vector<float> out;
  for (const cv::Vec3f& p : at)
    out.push_back(simd ? OrientationFromLevel(grad, p[0], p[1], p[2])
                       : Orientation(GradientSampler{grad}, p[0], p[1], p[2]));
  return out;
}

cv::Mat SurfDescriptorsForTest(const cv::Mat& level, const std::vector<cv::Vec4f>& at) {
  RECON_CHECK(level.type() == CV_8UC1);
  Gradient grad;
  ComputeGradient(level, &grad);
  cv::Mat out(static_cast<int>(at.size()), 64, CV_32F);
  for (size_t i = 0; i < at.size(); ++i) {
    Keypoint kp;
    kp.x = at[i][0];
    kp.y = at[i][1];
    kp.angle_deg = at[i][3];
    DescriptorFromLevel(grad, at[i][0], at[i][1], at[i][2], kp, false, false, false,
                        out.ptr<float>(static_cast<int>(i)));
  }
  return out;
}

FeatureSet DetectSurf(const cv::Mat& image, const SurfOptions& opts) {
  opts.Check();
  FeatureSet fs;
  fs.kind = DescriptorKind::kFloat32;
  fs.detector = "surf";
  const int dim = opts.extended ? 128 : 64;
  fs.descriptors = cv::Mat(0, dim, CV_32F);
  if (image.empty()) return fs;
  const cv::Mat gray = ToGray8(image);
  if (gray.cols < 9 || gray.rows < 9) return fs;

  Workspace& ws = ThreadWorkspace();
  Integral& ii = ws.ii;  // of the input image: the paper's scale space and Haar responses
  // On the pyramid with the default blur and border, every level (level 0 too) has its own
  // integral and the responses come from the levels' gradients: the input's is not needed.
  const bool input_integral =
      !opts.pyramid || !opts.gradients_from_levels || (opts.pre_blur_sigma <= 0.0 && !opts.mirror_border);
  if (input_integral) ComputeIntegral(gray, &ii);

  std::vector<Keypoint> candidates;
  PyramidLevels pyr;
  if (opts.pyramid)
    DetectOnPyramid(gray, opts, ws, &pyr, &candidates);
  else
    DetectOnScaleSpace(gray, opts, ws, &candidates);

  const std::vector<int> keep = SelectKeypoints(candidates, gray.cols, gray.rows, opts.max_keypoints, opts.grid_cols,
                                                opts.grid_rows, opts.grid_fill);
  fs.keypoints.reserve(keep.size());
  for (int idx : keep) fs.keypoints.push_back(candidates[idx]);

  const int n = static_cast<int>(fs.keypoints.size());
  fs.descriptors = cv::Mat(n, dim, CV_32F);
  DescribeKeypoints(opts, pyr, ws, &fs);
  return fs;
}

}  // namespace recon
