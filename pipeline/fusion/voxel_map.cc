#include "pipeline/fusion/voxel_map.h"

#include <Eigen/Eigenvalues>
#include <array>
#include <map>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <sstream>
#include <unordered_map>

#include "pipeline/config/check.h"
#include "pipeline/core/error.h"
#include "pipeline/fusion/voxel_key.h"
#include "pipeline/fusion/voxel_map_options.h"

namespace recon {

using fusion_internal::CellIndex;
using fusion_internal::HashKey;
using fusion_internal::kEmptyKey;
using fusion_internal::PackKey;
using fusion_internal::UnpackKey;

namespace {

std::string Str(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// The shard count is fixed (not the thread count) so that the partition, and with it every
// floating-point summation order, is the same for any number of threads.
constexpr int kShardBits = 6;
constexpr int kNumShards = 1 << kShardBits;

struct Slot {
  uint64_t key = kEmptyKey;
  float pos[3];
  float nrm[3];
  float col[3];  // R, G, B in [0, 255]
  float weight;
  uint32_t count;
};

// The pixels of one image tile that fell into one voxel: weighted means and total weight.
struct Contribution {
  uint64_t key;
  float pos[3];    // world, m
  float nrm[3];    // world (mean of unit normals or zeros)
  float col[3];    // R, G, B
  float weight;    // sum of the pixel weights
  uint32_t count;  // pixels
};
constexpr int kTile = 8;

// Open addressing, linear probing, load factor <= 1/2. Slots store the voxel in place so a lookup
// touches one cache line.
class Shard {
 public:
  Shard() { slots_.resize(kInitialSlots); }

  Slot* FindOrInsert(uint64_t key, uint64_t hash, bool* inserted) {
    if (2 * (size_ + 1) > slots_.size()) Grow();
    const size_t mask = slots_.size() - 1;
    size_t i = hash & mask;
    while (true) {
      Slot& s = slots_[i];
      if (s.key == key) {
        *inserted = false;
        return &s;
      }
      if (s.key == kEmptyKey) {
        s.key = key;
        s.weight = 0.0f;
        s.count = 0;
        for (int a = 0; a < 3; ++a) s.pos[a] = s.nrm[a] = s.col[a] = 0.0f;
        ++size_;
        *inserted = true;
        return &s;
      }
      i = (i + 1) & mask;
    }
  }
  const Slot* Find(uint64_t key, uint64_t hash) const {
    const size_t mask = slots_.size() - 1;
    size_t i = hash & mask;
    while (true) {
      const Slot& s = slots_[i];
      if (s.key == key) return &s;
      if (s.key == kEmptyKey) return nullptr;
      i = (i + 1) & mask;
    }
  }
  size_t size() const { return size_; }
  size_t bytes() const { return slots_.capacity() * sizeof(Slot); }
  const std::vector<Slot>& slots() const { return slots_; }

 private:
  static constexpr size_t kInitialSlots = 1024;
  void Grow() {
    std::vector<Slot> old;
    old.swap(slots_);
    slots_.assign(old.size() * 2, Slot{});
    const size_t mask = slots_.size() - 1;
    for (const Slot& s : old) {
      if (s.key == kEmptyKey) continue;
      size_t i = HashKey(s.key) & mask;
      while (slots_[i].key != kEmptyKey) i = (i + 1) & mask;
      slots_[i] = s;
    }
  }
  std::vector<Slot> slots_;
  size_t size_ = 0;
};

// floor() without the libm call (std::floor is not inlined without SSE4.1). |x| < 2^20 here.
inline int64_t FastFloor(float x) {
  const int64_t i = static_cast<int64_t>(x);
  return (static_cast<float>(i) > x) ? i - 1 : i;
}

// Eight floats processed together (GCC/Clang vector extension: one AVX register with the
// project's x86-64-v3, two SSE registers on the baseline; the sums are the same either way).
constexpr int kLanes = 8;
typedef float Lanes __attribute__((vector_size(kLanes * sizeof(float))));
inline Lanes Load(const float* p) {
  Lanes v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}
inline Lanes Splat(float x) { return Lanes{x, x, x, x, x, x, x, x}; }

inline int ShardOf(uint64_t hash) { return static_cast<int>(hash >> (64 - kShardBits)); }

}  // namespace

void OutlierRemovalOptions::Check(const std::string& p) const {
  if (k_neighbours < 1 || k_neighbours > 256)
    throw ConfigError("must be in [1, 256], got " + std::to_string(k_neighbours), p + "k_neighbours");
  if (!(std_ratio > 0.0)) throw ConfigError("must be > 0, got " + Str(std_ratio), p + "std_ratio");
  if (search_radius_voxels < 1 || search_radius_voxels > 5)
    throw ConfigError("must be in [1, 5], got " + std::to_string(search_radius_voxels), p + "search_radius_voxels");
}

void VoxelFusionOptions::Check() const {
  CheckLimits(*this);  // the field table's ranges (the documented ones, config/defaults.yaml)
  depth_filter.Check("depth_filter.");
  noise.Check("noise.");
  if (normal_radius_px < 1 || normal_radius_px > 10)
    throw ConfigError("must be in [1, 10], got " + std::to_string(normal_radius_px), "normal_radius_px");
  if (pixel_stride < 1 || pixel_stride > 16)
    throw ConfigError("must be in [1, 16], got " + std::to_string(pixel_stride), "pixel_stride");
  if (min_observations < 1) throw ConfigError("must be >= 1, got 0", "min_observations");
  if (!(surface_projection_radius_m == 0.0 ||
        (surface_projection_radius_m >= voxel_size_m && surface_projection_radius_m <= 20 * voxel_size_m)))
    throw ConfigError("must be 0 (off) or in [1, 20] * voxel_size_m (" + Str(voxel_size_m) + "), got " +
                          Str(surface_projection_radius_m),
                      "surface_projection_radius_m");
  outlier_removal.Check("outlier_removal.");
}

struct VoxelMap::Impl {
  Shard shards[kNumShards];
  std::vector<std::vector<Contribution>> tile_rows;  // per-frame scratch, per row of tiles
  // Per-frame scratch: per row of tiles and shard, the indices of the row's contributions.
  std::vector<std::vector<std::vector<uint32_t>>> row_buckets;
};

VoxelMap::VoxelMap(const VoxelFusionOptions& options) : options_(options), impl_(new Impl) { options_.Check(); }
VoxelMap::~VoxelMap() = default;
VoxelMap::VoxelMap(VoxelMap&&) noexcept = default;
VoxelMap& VoxelMap::operator=(VoxelMap&&) noexcept = default;

namespace {

// Per-frame constants of the pixel loop of Integrate.
struct PixelGeometry {
  int width = 0, height = 0, stride = 1;
  Eigen::Matrix3f R;                           // world_from_cam rotation
  Eigen::Vector3f t;                           // world_from_cam translation, m
  float fx = 0, fy = 0;                        // px
  std::vector<float> xs, ys;                   // normalised coordinates of the pixel columns and rows
  float inv_voxel = 0;                         // 1 / voxel edge, 1/m
  int nr = 1;                                  // px, normal_radius_px
  float jump = 0;                              // neighbours with |z_n - z| > jump * z are not used for normals
  float s1 = 0, sig0 = 0, sigk = 0, zref = 0;  // depth noise model; s1 = sigma at 1 m
};

PixelGeometry MakePixelGeometry(const Intrinsics& K, const Rigid3d& world_from_cam, const VoxelFusionOptions& o) {
  PixelGeometry g;
  g.width = K.width, g.height = K.height, g.stride = o.pixel_stride;
  g.R = world_from_cam.R().cast<float>();
  g.t = world_from_cam.translation.cast<float>();
  g.fx = static_cast<float>(K.fx), g.fy = static_cast<float>(K.fy);
  g.xs.resize(g.width), g.ys.resize(g.height);
  for (int u = 0; u < g.width; ++u) g.xs[u] = static_cast<float>((u - K.cx) / K.fx);
  for (int v = 0; v < g.height; ++v) g.ys[v] = static_cast<float>((v - K.cy) / K.fy);
  g.inv_voxel = static_cast<float>(1.0 / o.voxel_size_m);
  g.nr = o.normal_radius_px;
  g.jump = static_cast<float>((o.depth_filter.edge_jump_ratio > 0 ? o.depth_filter.edge_jump_ratio : 0.1) * g.nr);
  g.s1 = static_cast<float>(o.noise.SigmaM(1.0));
  g.sig0 = static_cast<float>(o.noise.sigma_base_m), g.sigk = static_cast<float>(o.noise.sigma_quadratic_per_m),
  g.zref = static_cast<float>(o.noise.z_ref_m);
  return g;
}

// World normal at pixel (u, v) of depth z, facing the camera, from the depth gradient (central
// or one-sided differences over nr pixels; neighbours across a depth jump are ignored); zero when
// a gradient is undefined. For P = z (xs, ys, 1): dP/du x dP/dv ~ (-z_u fx, -z_v fy,
// z_u fx xs + z_v fy ys + z), pointing away from the camera; it is negated.
Eigen::Vector3f PixelNormal(const cv::Mat& depth, const PixelGeometry& g, int u, int v, float z) {
  const int nr = g.nr;
  const float lim = g.jump * z;
  auto neighbour = [&](int uu, int vv) -> float {
    if (uu < 0 || vv < 0 || uu >= g.width || vv >= g.height) return 0.0f;
    const float zn = depth.ptr<float>(vv)[uu];
    return (zn != 0.0f && std::fabs(zn - z) <= lim) ? zn : 0.0f;
  };
  auto gradient = [&](float zm, float zp, float* gr) {
    if (zm != 0.0f && zp != 0.0f)
      *gr = (zp - zm) * (0.5f / nr);
    else if (zp != 0.0f)
      *gr = (zp - z) * (1.0f / nr);
    else if (zm != 0.0f)
      *gr = (z - zm) * (1.0f / nr);
    else
      return false;
    return true;
  };
  float zu, zv;
  Eigen::Vector3f n = Eigen::Vector3f::Zero();
  if (gradient(neighbour(u - nr, v), neighbour(u + nr, v), &zu) &&
      gradient(neighbour(u, v - nr), neighbour(u, v + nr), &zv)) {
    const Eigen::Vector3f nc(zu * g.fx, zv * g.fy, -(zu * g.fx * g.xs[u] + zv * g.fy * g.ys[v] + z));
    const float len = nc.norm();
    if (len > 0.0f) n = g.R * (nc / len);
  }
  return n;
}

// The pixels of one tile merged per voxel, in pixel order: weighted sums, then means.
class TileMerge {
 public:
  void Add(uint64_t key, float w, const Eigen::Vector3f& pw, const Eigen::Vector3f& n, const cv::Vec3b& bgr) {
    int e = last_;
    if (e < 0 || acc_[e].key != key) {
      e = -1;
      for (int k = 0; k < n_; ++k)
        if (acc_[k].key == key) {
          e = k;
          break;
        }
      if (e < 0) {
        e = n_++;
        Contribution& c = acc_[e];
        c.key = key;
        c.weight = 0.0f;
        c.count = 0;
        for (int k = 0; k < 3; ++k) c.pos[k] = c.nrm[k] = c.col[k] = 0.0f;
      }
      last_ = e;
    }
    Contribution& c = acc_[e];
    c.weight += w;
    ++c.count;
    for (int k = 0; k < 3; ++k) {
      c.pos[k] += w * pw[k];
      c.nrm[k] += w * n[k];
    }
    c.col[0] += w * bgr[2];
    c.col[1] += w * bgr[1];
    c.col[2] += w * bgr[0];
  }
  // Appends the means to out and starts the next tile.
  void Emit(std::vector<Contribution>* out) {
    for (int k = 0; k < n_; ++k) {
      Contribution c = acc_[k];
      const float inv = 1.0f / c.weight;
      for (int m = 0; m < 3; ++m) {
        c.pos[m] *= inv;
        c.nrm[m] *= inv;
        c.col[m] *= inv;
      }
      out->push_back(c);
    }
    n_ = 0, last_ = -1;
  }

 private:
  Contribution acc_[kTile * kTile];
  int n_ = 0, last_ = -1;
};

// The merged contributions of the tiles of row ty (tile order) into out; returns the pixels
// outside the key range.
size_t MergeTileRow(const cv::Mat& depth, const cv::Mat& color_bgr, const PixelGeometry& g, int ty, int tiles_x,
                    std::vector<Contribution>* out) {
  out->clear();
  size_t out_of_range = 0;
  TileMerge merge;
  for (int tx = 0; tx < tiles_x; ++tx) {
    for (int j = 0; j < kTile; ++j) {
      const int v = (ty * kTile + j) * g.stride;
      if (v >= g.height) break;
      const float* zrow = depth.ptr<float>(v);
      const cv::Vec3b* crow = color_bgr.ptr<cv::Vec3b>(v);
      for (int i = 0; i < kTile; ++i) {
        const int u = (tx * kTile + i) * g.stride;
        if (u >= g.width) break;
        const float z = zrow[u];
        if (z == 0.0f) continue;
        const Eigen::Vector3f pc(g.xs[u] * z, g.ys[v] * z, z);
        const Eigen::Vector3f pw = g.R * pc + g.t;
        const float gx = pw.x() * g.inv_voxel, gy = pw.y() * g.inv_voxel, gz = pw.z() * g.inv_voxel;
        constexpr float kLimit = static_cast<float>(fusion_internal::kKeyOffset) - 1.0f;
        if (!(std::fabs(gx) < kLimit && std::fabs(gy) < kLimit && std::fabs(gz) < kLimit)) {
          ++out_of_range;
          continue;
        }
        const int64_t ix = FastFloor(gx), iy = FastFloor(gy), iz = FastFloor(gz);
        const Eigen::Vector3f n = PixelNormal(depth, g, u, v, z);
        const float dz = z - g.zref;
        const float sigma = g.sig0 + g.sigk * dz * dz;
        const float w = (g.s1 * g.s1) / (sigma * sigma);
        merge.Add(PackKey(ix, iy, iz), w, pw, n, crow[u]);
      }
    }
    merge.Emit(out);
  }
  return out_of_range;
}

// Folds the contributions of shard s (row by row, in tile order) into its voxels; returns the
// voxels created.
size_t FoldIntoShard(const std::vector<std::vector<Contribution>>& rows,
                     const std::vector<std::vector<std::vector<uint32_t>>>& row_buckets, int s, Shard* shard) {
  size_t created = 0;
  for (size_t ty = 0; ty < rows.size(); ++ty) {
    for (uint32_t ci : row_buckets[ty][s]) {
      const Contribution* cb = &rows[ty][ci];
      bool inserted;
      Slot* slot = shard->FindOrInsert(cb->key, HashKey(cb->key), &inserted);
      if (inserted) ++created;
      const float w_new = slot->weight + cb->weight;
      const float f = cb->weight / w_new;
      for (int k = 0; k < 3; ++k) {
        slot->pos[k] += f * (cb->pos[k] - slot->pos[k]);
        slot->nrm[k] += f * (cb->nrm[k] - slot->nrm[k]);
        slot->col[k] += f * (cb->col[k] - slot->col[k]);
      }
      slot->weight = w_new;
      slot->count += cb->count;
    }
  }
  return created;
}

}  // namespace

VoxelIntegrateStats VoxelMap::Integrate(const cv::Mat& color_bgr, const cv::Mat& depth_m, const Intrinsics& K,
                                        const Rigid3d& world_from_cam) {
  CheckFusionFrame(color_bgr, depth_m, K);
  VoxelIntegrateStats stats;
  const cv::Mat depth = FilterDepth(depth_m, options_.depth_filter, &stats.filter);

  // Pixels are processed in tiles of kTile x kTile used pixels; the pixels of a tile that fall
  // into one voxel are merged first (weighted means, in pixel order), which cuts the hash updates
  // by the number of pixels per voxel. Tiles are fixed by the image, not by the threads.
  const PixelGeometry g = MakePixelGeometry(K, world_from_cam, options_);
  const int span = kTile * g.stride;
  const int tiles_x = (g.width + span - 1) / span, tiles_y = (g.height + span - 1) / span;
  auto& rows = impl_->tile_rows;
  rows.resize(tiles_y);
  std::vector<size_t> out_of_range(tiles_y, 0), row_points(tiles_y, 0);
  auto& row_buckets = impl_->row_buckets;
  row_buckets.resize(tiles_y);
  for (auto& b : row_buckets) b.resize(kNumShards);
#pragma omp parallel for schedule(dynamic, 1)
  for (int ty = 0; ty < tiles_y; ++ty) {
    out_of_range[ty] = MergeTileRow(depth, color_bgr, g, ty, tiles_x, &rows[ty]);
    // Bucket this row's merged contributions by shard (in tile order).
    auto& buckets = row_buckets[ty];
    for (auto& b : buckets) b.clear();
    for (uint32_t k = 0; k < rows[ty].size(); ++k) {
      buckets[ShardOf(HashKey(rows[ty][k].key))].push_back(k);
      row_points[ty] += rows[ty][k].count;
    }
  }
  for (size_t n : out_of_range) stats.out_of_range += n;
  for (size_t n : row_points) stats.points_integrated += n;

  // Each shard takes its contributions row by row, in tile order.
  std::vector<size_t> created(kNumShards, 0);
#pragma omp parallel for schedule(dynamic, 1)
  for (int s = 0; s < kNumShards; ++s) created[s] = FoldIntoShard(rows, row_buckets, s, &impl_->shards[s]);
  for (size_t n : created) stats.new_voxels += n;
  ++num_frames_;
  return stats;
}

size_t VoxelMap::NumVoxels() const {
  size_t n = 0;
  for (const Shard& s : impl_->shards) n += s.size();
  return n;
}

size_t VoxelMap::MemoryBytes() const {
  size_t bytes = sizeof(Impl);
  for (const auto& r : impl_->tile_rows) bytes += r.capacity() * sizeof(Contribution);
  for (const Shard& s : impl_->shards) bytes += s.bytes();
  for (const auto& r : impl_->row_buckets)
    for (const auto& b : r) bytes += b.capacity() * sizeof(uint32_t) + sizeof(b);
  return bytes;
}

PointCloud VoxelMap::ExtractPoints() const {
  std::vector<const Slot*> kept;
  kept.reserve(NumVoxels());
  for (const Shard& shard : impl_->shards)
    for (const Slot& s : shard.slots())
      if (s.key != kEmptyKey && s.count >= options_.min_observations) kept.push_back(&s);
  std::sort(kept.begin(), kept.end(), [](const Slot* a, const Slot* b) { return a->key < b->key; });

  PointCloud cloud;
  cloud.points.resize(kept.size());
  cloud.normals.resize(kept.size());
  cloud.colors_rgb.resize(kept.size());
#pragma omp parallel for schedule(static)
  for (long i = 0; i < static_cast<long>(kept.size()); ++i) {
    const Slot& s = *kept[i];
    cloud.points[i] = Eigen::Vector3f(s.pos[0], s.pos[1], s.pos[2]);
    Eigen::Vector3f n(s.nrm[0], s.nrm[1], s.nrm[2]);
    const float len = n.norm();
    cloud.normals[i] = len > 1e-6f ? Eigen::Vector3f(n / len) : Eigen::Vector3f::Zero();
    for (int k = 0; k < 3; ++k)
      cloud.colors_rgb[i][k] = static_cast<uint8_t>(std::clamp(std::lround(s.col[k]), 0l, 255l));
  }
  if (options_.surface_projection_radius_m > 0) {
    // Weight(z) = SigmaM(1)^2 / sigma(z)^2 per pixel, so count / weight * SigmaM(1)^2 is the
    // voxel's mean pixel noise variance (harmonic over its pixels).
    const double s1 = options_.noise.SigmaM(1.0);
    std::vector<float> weights(kept.size()), noise_var(kept.size());
    for (size_t i = 0; i < kept.size(); ++i) {
      weights[i] = kept[i]->weight;
      noise_var[i] = static_cast<float>(s1 * s1 * kept[i]->count / kept[i]->weight);
    }
    cloud =
        ProjectOntoLocalPlanes(cloud, weights, noise_var, options_.surface_projection_radius_m, options_.voxel_size_m);
  }
  if (!options_.outlier_removal.enabled) return cloud;

  const std::vector<size_t> inliers =
      StatisticalOutlierInliers(cloud.points, options_.voxel_size_m, options_.outlier_removal);
  PointCloud out;
  out.points.reserve(inliers.size());
  out.normals.reserve(inliers.size());
  out.colors_rgb.reserve(inliers.size());
  for (size_t i : inliers) {
    out.points.push_back(cloud.points[i]);
    out.normals.push_back(cloud.normals[i]);
    out.colors_rgb.push_back(cloud.colors_rgb[i]);
  }
  return out;
}

namespace {

constexpr int kReach = 2;  // cells of half the radius: neighbours of a centre lie within +-2 cells

// Neighbour grid of ProjectOntoLocalPlanes: cells of half the radius, points sorted by cell key,
// their attributes stored in that order. The key has x in its low bits, so the cells x-2..x+2 of
// one (y, z) row are one contiguous range of cells (and of points).
struct NeighbourGrid {
  double inv_cell = 0;                   // 1/m
  std::vector<uint32_t> order;           // point indices by cell key
  std::vector<uint64_t> cell_key;        // the non-empty cells, in key order
  std::vector<uint32_t> cell_begin;      // cell k's points: [cell_begin[k], cell_begin[k + 1]) of order
  std::vector<float> x, y, z, w, noise;  // position (m), weight and noise variance (m^2), in order
  uint64_t CellKey(const Eigen::Vector3f& p) const {
    int64_t c[3];
    for (int k = 0; k < 3; ++k) c[k] = static_cast<int64_t>(std::floor(p[k] * inv_cell));
    return PackKey(c[0], c[1], c[2]);
  }
};

NeighbourGrid MakeNeighbourGrid(const PointCloud& cloud, const std::vector<float>& weights,
                                const std::vector<float>& noise_var, double radius_m) {
  NeighbourGrid g;
  const std::vector<Eigen::Vector3f>& points = cloud.points;
  const size_t n = points.size();
  const double cell_m = 0.5 * radius_m;
  g.inv_cell = 1.0 / cell_m;
  std::vector<uint64_t> key(n);
  for (size_t i = 0; i < n; ++i) key[i] = g.CellKey(points[i]);
  g.order.resize(n);
  std::iota(g.order.begin(), g.order.end(), 0u);
  std::stable_sort(g.order.begin(), g.order.end(), [&](uint32_t a, uint32_t b) { return key[a] < key[b]; });
  for (size_t j = 0; j < n; ++j)
    if (j == 0 || key[g.order[j]] != key[g.order[j - 1]]) {
      g.cell_key.push_back(key[g.order[j]]);
      g.cell_begin.push_back(static_cast<uint32_t>(j));
    }
  g.cell_begin.push_back(static_cast<uint32_t>(n));
  g.x.resize(n), g.y.resize(n), g.z.resize(n), g.w.resize(n), g.noise.resize(n);
  for (size_t j = 0; j < n; ++j) {
    const uint32_t q = g.order[j];
    g.x[j] = points[q].x(), g.y[j] = points[q].y(), g.z[j] = points[q].z();
    g.w[j] = weights[q], g.noise[j] = noise_var[q];
  }
  return g;
}

// Candidate arrays of the cells around one cell, in a fixed order (so every sum below depends
// only on the centre's cell, not on which thread or cache gathered it), with each gathered cell's
// (y, z) row's offset from the centre cell and end in the arrays (so KernelSums can skip rows out
// of reach).
struct Candidates {
  uint64_t key = kEmptyKey;
  int64_t centre_cell[3] = {0, 0, 0};
  std::vector<float> x, y, z, w, noise;
  std::vector<std::array<int8_t, 2>> row_offset;  // (dy, dz) cells
  std::vector<uint32_t> row_end;
  template <typename T> static void Append(std::vector<T>* to, const std::vector<T>& from, uint32_t b, uint32_t e) {
    to->insert(to->end(), from.begin() + b, from.begin() + e);
  }
  __attribute__((noinline)) void Gather(uint64_t cell_key, const NeighbourGrid& grid) {
    key = cell_key;
    x.clear(), y.clear(), z.clear(), w.clear(), noise.clear(), row_offset.clear(), row_end.clear();
    int64_t* c = centre_cell;
    UnpackKey(cell_key, &c[0], &c[1], &c[2]);
    auto from = grid.cell_key.begin();
    for (int dz = -kReach; dz <= kReach; ++dz)
      for (int dy = -kReach; dy <= kReach; ++dy) {
        // Rows come in increasing key order, so each search starts where the last one ended.
        const uint64_t lo = PackKey(c[0] - kReach, c[1] + dy, c[2] + dz),
                       hi = PackKey(c[0] + kReach, c[1] + dy, c[2] + dz);
        from = std::lower_bound(from, grid.cell_key.end(), lo);
        const auto to = std::upper_bound(from, grid.cell_key.end(), hi);
        if (to == from) continue;
        const uint32_t b = grid.cell_begin[from - grid.cell_key.begin()],
                       e = grid.cell_begin[to - grid.cell_key.begin()];
        from = to;
        Append(&x, grid.x, b, e), Append(&y, grid.y, b, e), Append(&z, grid.z, b, e);
        Append(&w, grid.w, b, e), Append(&noise, grid.noise, b, e);
        row_offset.push_back({static_cast<int8_t>(dy), static_cast<int8_t>(dz)});
        row_end.push_back(static_cast<uint32_t>(x.size()));
      }
    // Padding to whole lanes: zero weight, far away (part of the last row).
    while (x.size() % kLanes != 0) {
      x.push_back(1e30f), y.push_back(1e30f), z.push_back(1e30f);
      w.push_back(0.0f), noise.push_back(0.0f);
    }
    if (!row_end.empty()) row_end.back() = static_cast<uint32_t>(x.size());
  }
};

// Kernel-weighted sums of the candidates around centre c: weight, noise, first and second
// moments of the offsets (x, y, z, xx, xy, xz, yy, yz, zz), and how many have weight.
struct PlaneSums {
  double sum[11];
  int count = 0;
};

// Sums centred on c (float: offsets are below the radius), in kLanes independent partial sums
// (candidate j goes to lane j % kLanes; the arrays are padded with zero-weight candidates), added
// up in lane order: vectorised, and the result does not depend on the machine or thread.
// Blocks of kLanes candidates that lie wholly in (y, z) rows of cells beyond the radius (box distance, with a
// margin over float rounding) are skipped: their kernel is exactly 0, so every lane's sum is the
// same bits as with them.
PlaneSums KernelSums(const Candidates& cand, const Eigen::Vector3f& c, float inv_r2, double cell_m) {
  const float* px = cand.x.data();
  const float* py = cand.y.data();
  const float* pz = cand.z.data();
  const float* pw = cand.w.data();
  const float* pn = cand.noise.data();
  const Lanes cx = Splat(c.x()), cy = Splat(c.y()), cz = Splat(c.z()), one = Splat(1.0f), zero = Splat(0.0f),
              ir2 = Splat(inv_r2);
  Lanes acc[11];
  for (Lanes& a : acc) a = zero;
  Lanes cnt = zero;
  const double reach2 = 1.0001 / inv_r2;
  size_t next_block = 0, row_begin = 0;
  for (size_t row = 0; row < cand.row_end.size(); ++row) {
    const size_t cb = row_begin, ce = cand.row_end[row];
    row_begin = ce;
    double d2 = 0;
    for (int a = 0; a < 2; ++a) {
      const double lo = (cand.centre_cell[a + 1] + cand.row_offset[row][a]) * cell_m - c[a + 1], hi = lo + cell_m;
      const double d = lo > 0 ? lo : (hi < 0 ? -hi : 0.0);
      d2 += d * d;
    }
    if (d2 > reach2) continue;
    const size_t first = std::max(next_block, cb / kLanes), last = (ce - 1) / kLanes;
    next_block = last + 1;
    for (size_t j = first * kLanes; j <= last * kLanes; j += kLanes) {
      const Lanes dx = Load(px + j) - cx, dy = Load(py + j) - cy, dz = Load(pz + j) - cz;
      Lanes k = one - (dx * dx + dy * dy + dz * dz) * ir2;
      k = k > zero ? k : zero;
      const Lanes w = Load(pw + j) * k * k;  // observation weight x smooth kernel; 0 outside r
      acc[0] += w;
      acc[1] += w * Load(pn + j);
      acc[2] += w * dx, acc[3] += w * dy, acc[4] += w * dz;
      acc[5] += w * dx * dx, acc[6] += w * dx * dy, acc[7] += w * dx * dz;
      acc[8] += w * dy * dy, acc[9] += w * dy * dz, acc[10] += w * dz * dz;
      cnt += w > zero ? one : zero;
    }
  }
  PlaneSums r;
  for (int a = 0; a < 11; ++a) {
    r.sum[a] = 0;
    for (int l = 0; l < kLanes; ++l) r.sum[a] += acc[a][l];
  }
  for (int l = 0; l < kLanes; ++l) r.count += static_cast<int>(cnt[l]);
  return r;
}

// One MLS step from the sums around a centre: the plane's normal (oriented like prior_normal)
// and the centre's move onto it (m). False where the neighbourhood is not a surface patch (then
// the centre stays). *repeat: whether the noise leaves enough lean for another fit to help.
bool PlaneStep(const PlaneSums& ps, double within_voxel_var, float converged2, const Eigen::Vector3f& prior_normal,
               Eigen::Vector3f* step, Eigen::Vector3f* normal, bool* repeat) {
  const double sw = ps.sum[0], sn = ps.sum[1], sx = ps.sum[2], sy = ps.sum[3], sz = ps.sum[4], sxx = ps.sum[5],
               sxy = ps.sum[6], sxz = ps.sum[7], syy = ps.sum[8], syz = ps.sum[9], szz = ps.sum[10];
  if (ps.count < 6 || !(sw > 0)) return false;
  const double inv = 1.0 / sw;
  const Eigen::Vector3d mean(sx * inv, sy * inv, sz * inv);  // relative to the centre
  Eigen::Matrix3d cov;
  cov << sxx * inv, sxy * inv, sxz * inv, sxy * inv, syy * inv, syz * inv, sxz * inv, syz * inv, szz * inv;
  cov -= mean * mean.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(cov);
  // Only where the neighbourhood is a surface patch (not an edge, corner or blob): the spread
  // across the plane, less the part the depth noise explains, is small against the extent. Noise
  // spreads the voxel means by the pixels' variance less what stays inside a voxel (law of total
  // variance; at most voxel^2 / 12, a uniform spread over the voxel).
  const double noise = std::max(0.0, sn * inv - within_voxel_var);
  const Eigen::Vector3d ev = es.eigenvalues().cwiseMax(0.0);
  const double thickness = std::max(0.0, ev[0] - noise);
  if (thickness > 0.1 * (thickness + ev[1] + ev[2])) return false;
  Eigen::Vector3d nrm = es.eigenvectors().col(0);
  if (nrm.cast<float>().dot(prior_normal) < 0) nrm = -nrm;
  // The centre c moves by the offset of its plane: c - ((c - mean) . n) n, with c at the origin.
  *step = (mean.dot(nrm) * nrm).cast<float>();
  *normal = nrm.cast<float>();
  // The lean of the fit is about noise / (noise + tangential variance) of the offset; where a
  // single fit leaves less than a tenth of it (thin layers: near range), one fit is kept.
  *repeat = !(step->squaredNorm() < converged2 || noise < 0.1 * (noise + 0.5 * (ev[1] + ev[2])));
  return true;
}

// Re-bins the projected points at the voxel size so that the collapsed layers become one point
// per voxel (weighted means, in the input order); output sorted by voxel key.
PointCloud RebinAtVoxels(const PointCloud& cloud, const std::vector<Eigen::Vector3f>& projected,
                         const std::vector<Eigen::Vector3f>& normal, const std::vector<float>& weights,
                         double voxel_size_m) {
  const size_t n = projected.size();
  const double inv_v = 1.0 / voxel_size_m;
  std::vector<uint64_t> vkey(n);
  for (size_t i = 0; i < n; ++i)
    vkey[i] = PackKey(static_cast<int64_t>(std::floor(projected[i].x() * inv_v)),
                      static_cast<int64_t>(std::floor(projected[i].y() * inv_v)),
                      static_cast<int64_t>(std::floor(projected[i].z() * inv_v)));
  std::vector<uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return vkey[a] < vkey[b]; });
  PointCloud out;
  for (size_t j = 0; j < n;) {
    size_t e = j;
    double sw = 0;
    Eigen::Vector3d sp = Eigen::Vector3d::Zero(), sn = Eigen::Vector3d::Zero(), sc = Eigen::Vector3d::Zero();
    while (e < n && vkey[order[e]] == vkey[order[j]]) {
      const uint32_t q = order[e++];
      const double w = weights[q];
      sw += w;
      sp += w * projected[q].cast<double>();
      sn += w * normal[q].cast<double>();
      sc += w * Eigen::Vector3d(cloud.colors_rgb[q][0], cloud.colors_rgb[q][1], cloud.colors_rgb[q][2]);
    }
    j = e;
    if (!(sw > 0)) continue;
    out.points.push_back((sp / sw).cast<float>());
    const double len = sn.norm();
    out.normals.push_back(len > 1e-9 ? Eigen::Vector3f((sn / len).cast<float>()) : Eigen::Vector3f::Zero());
    std::array<uint8_t, 3> c;
    for (int k = 0; k < 3; ++k) c[k] = static_cast<uint8_t>(std::clamp(std::lround(sc[k] / sw), 0l, 255l));
    out.colors_rgb.push_back(c);
  }
  return out;
}

}  // namespace

PointCloud ProjectOntoLocalPlanes(const PointCloud& cloud, const std::vector<float>& weights,
                                  const std::vector<float>& noise_var_m2, double radius_m, double voxel_size_m) {
  RECON_CHECK(radius_m > 0 && voxel_size_m > 0);
  RECON_CHECK(weights.size() == cloud.size() && noise_var_m2.size() == cloud.size() &&
              cloud.normals.size() == cloud.size() && cloud.colors_rgb.size() == cloud.size());
  const size_t n = cloud.size();
  // Neighbour grid with cells of half the radius: the neighbours of any centre in cell k lie in
  // cells k-2..k+2 (per axis), which are gathered once per cell into contiguous candidate arrays
  // (positions, weights, noise) and scanned for every point whose centre is in that cell.
  const NeighbourGrid grid = MakeNeighbourGrid(cloud, weights, noise_var_m2, radius_m);
  const double cell_m = 1.0 / grid.inv_cell;
  const float r2 = static_cast<float>(radius_m * radius_m), inv_r2 = 1.0f / r2;
  const double within_voxel_var = voxel_size_m * voxel_size_m / 12.0;
  constexpr int kMaxPasses = 2;
  const float converged2 = static_cast<float>(0.01 * voxel_size_m * voxel_size_m);  // (voxel / 10)^2
  std::vector<Eigen::Vector3f> projected(n), normal(n);
#pragma omp parallel
  {
    Candidates at_home, elsewhere;
#pragma omp for schedule(dynamic, 16)
    for (long hc = 0; hc < static_cast<long>(grid.cell_key.size()); ++hc) {
      for (uint32_t hj = grid.cell_begin[hc]; hj < grid.cell_begin[hc + 1]; ++hj) {
        const uint32_t i = grid.order[hj];
        projected[i] = cloud.points[i];
        normal[i] = cloud.normals[i];
        // MLS projection: fit the plane of the neighbours around the current centre, move the
        // centre onto it, repeat from there. Neighbourhoods centred on a point off the surface
        // lean towards it (with noise comparable to the radius a single fit leaves ~30 % of the
        // offset), so where the noise leaves more than 10 % the fit is repeated until the centre
        // moves less than a tenth of a voxel (at most kMaxPasses).
        Eigen::Vector3f c = cloud.points[i];
        for (int pass = 0; pass < kMaxPasses; ++pass) {
          const uint64_t ck = grid.CellKey(c);
          Candidates* cand = &at_home;
          if (ck != at_home.key) {
            if (pass == 0)
              at_home.Gather(ck, grid);
            else {
              cand = &elsewhere;
              if (ck != elsewhere.key) elsewhere.Gather(ck, grid);
            }
          }
          Eigen::Vector3f step, nrm;
          bool repeat = false;
          if (!PlaneStep(KernelSums(*cand, c, inv_r2, cell_m), within_voxel_var, converged2, cloud.normals[i], &step,
                         &nrm, &repeat))
            break;
          projected[i] = c = c + step;
          normal[i] = nrm;
          if (!repeat) break;
        }
      }
    }
  }
  return RebinAtVoxels(cloud, projected, normal, weights, voxel_size_m);
}

std::vector<size_t> StatisticalOutlierInliers(const std::vector<Eigen::Vector3f>& points, double cell_m,
                                              const OutlierRemovalOptions& o) {
  RECON_CHECK(cell_m > 0);
  const size_t n = points.size();
  const double inv = 1.0 / cell_m;
  // Cells: points sorted by cell key, then a map key -> [begin, end) in that order.
  std::vector<uint64_t> keys(n);
  std::vector<std::array<int64_t, 3>> cells(n);
  std::vector<char> valid(n, 1);
  for (size_t i = 0; i < n; ++i) {
    int64_t c[3] = {0, 0, 0};
    for (int k = 0; k < 3; ++k)
      if (!CellIndex(points[i][k], inv, &c[k])) valid[i] = 0;
    if (!valid[i]) {
      keys[i] = kEmptyKey;
      continue;
    }
    cells[i] = {c[0], c[1], c[2]};
    keys[i] = PackKey(c[0], c[1], c[2]);
  }
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return keys[a] < keys[b]; });
  std::unordered_map<uint64_t, std::pair<size_t, size_t>> range;
  range.reserve(n);
  for (size_t j = 0; j < n;) {
    size_t e = j;
    while (e < n && keys[order[e]] == keys[order[j]]) ++e;
    if (keys[order[j]] != kEmptyKey) range[keys[order[j]]] = {j, e};
    j = e;
  }

  const int k = o.k_neighbours;
  const float missing = static_cast<float>((o.search_radius_voxels + 1) * cell_m);
  std::vector<float> mean_dist(n, missing);
#pragma omp parallel for schedule(dynamic, 1024)
  for (long li = 0; li < static_cast<long>(n); ++li) {
    const size_t i = static_cast<size_t>(li);
    if (!valid[i]) continue;
    std::vector<float> d;
    d.reserve(64);
    for (int rad = 1; rad <= o.search_radius_voxels; ++rad) {
      d.clear();
      for (int dz = -rad; dz <= rad; ++dz)
        for (int dy = -rad; dy <= rad; ++dy)
          for (int dx = -rad; dx <= rad; ++dx) {
            const int64_t cx = cells[i][0] + dx, cy = cells[i][1] + dy, cz = cells[i][2] + dz;
            if (!fusion_internal::InKeyRange(cx) || !fusion_internal::InKeyRange(cy) ||
                !fusion_internal::InKeyRange(cz))
              continue;
            auto it = range.find(PackKey(cx, cy, cz));
            if (it == range.end()) continue;
            for (size_t j = it->second.first; j < it->second.second; ++j)
              if (order[j] != i) d.push_back((points[order[j]] - points[i]).norm());
          }
      if (static_cast<int>(d.size()) >= k) break;
    }
    if (d.empty()) continue;
    const size_t m = std::min<size_t>(k, d.size());
    std::partial_sort(d.begin(), d.begin() + m, d.end());
    double s = 0;
    for (size_t j = 0; j < m; ++j) s += d[j];
    mean_dist[i] = static_cast<float>(s / m);
  }
  double sum = 0, sum2 = 0;
  for (float d : mean_dist) {
    sum += d;
    sum2 += double(d) * d;
  }
  const double mean = n ? sum / n : 0.0;
  const double var = n ? std::max(0.0, sum2 / n - mean * mean) : 0.0;
  const double limit = mean + o.std_ratio * std::sqrt(var);
  std::vector<size_t> inliers;
  inliers.reserve(n);
  for (size_t i = 0; i < n; ++i)
    if (valid[i] && mean_dist[i] <= limit) inliers.push_back(i);
  return inliers;
}

PointCloud VoxelMeanPoints(const std::vector<Eigen::Vector3f>& world_points, double voxel_size_m,
                           int min_observations) {
  if (!(voxel_size_m > 0)) throw ConfigError("voxel size must be > 0", "voxel_size_m");
  struct Sum {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    int n = 0;
  };
  std::map<std::array<int64_t, 3>, Sum> voxels;
  for (const Eigen::Vector3f& p : world_points) {
    if (!p.allFinite()) continue;
    const std::array<int64_t, 3> key = {static_cast<int64_t>(std::floor(p.x() / voxel_size_m)),
                                        static_cast<int64_t>(std::floor(p.y() / voxel_size_m)),
                                        static_cast<int64_t>(std::floor(p.z() / voxel_size_m))};
    Sum& s = voxels[key];
    s.p += p.cast<double>();
    ++s.n;
  }
  PointCloud out;
  for (const auto& [key, s] : voxels) {
    if (s.n < min_observations) continue;
    out.points.push_back((s.p / s.n).cast<float>());
    out.normals.push_back(Eigen::Vector3f::Zero());
    out.colors_rgb.push_back({200, 200, 200});
  }
  return out;
}

}  // namespace recon
