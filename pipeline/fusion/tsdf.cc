#include "pipeline/fusion/tsdf.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <unordered_map>
#include <vector>

#include "pipeline/config/check.h"
#include "pipeline/core/error.h"
#include "pipeline/fusion/marching_cubes_table.h"
#include "pipeline/fusion/voxel_key.h"
#include "pipeline/fusion/tsdf_options.h"

namespace recon {

using fusion_internal::HashKey;
using fusion_internal::kCentroid;
using fusion_internal::kEmptyKey;
using fusion_internal::MarchingCubesTable;
using fusion_internal::McCase;
using fusion_internal::PackKey;
using fusion_internal::UnpackKey;

namespace {

constexpr int kSide = TsdfVolume::kBlockSide;
constexpr int kVoxelsPerBlock = kSide * kSide * kSide;
// Block coordinates are limited so that global voxel coordinates fit the 20-bit fields of the
// mesh edge keys.
constexpr int64_t kMaxBlockCoord = int64_t{1} << 16;
constexpr int64_t kEdgeOffset = int64_t{1} << 19;

std::string Str(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

struct Block {
  float tsdf[kVoxelsPerBlock];
  float weight[kVoxelsPerBlock];
  float color[kVoxelsPerBlock][3];      // R, G, B
  float color_weight[kVoxelsPerBlock];  // weight of the near-surface observations that set `color`
  Block() {
    std::fill(std::begin(tsdf), std::end(tsdf), 1.0f);
    std::fill(std::begin(weight), std::end(weight), 0.0f);
    std::fill(std::begin(color_weight), std::end(color_weight), 0.0f);
    for (auto& c : color) c[0] = c[1] = c[2] = 0.0f;
  }
};

inline int64_t FloorDiv(int64_t a, int64_t b) {
  const int64_t q = a / b;
  return (a % b != 0 && ((a < 0) != (b < 0))) ? q - 1 : q;
}
// floor() for the block range; inlined (std::floor is a libm call without SSE4.1).
inline int64_t FastFloor(float x) {
  const int64_t i = static_cast<int64_t>(x);
  return (static_cast<float>(i) > x) ? i - 1 : i;
}
inline int LocalIndex(int x, int y, int z) { return x + kSide * (y + kSide * z); }

// Mesh edge key: global voxel coordinates of the edge's lower corner (20 bits each) and the axis.
inline uint64_t EdgeKey(int64_t gx, int64_t gy, int64_t gz, int axis) {
  return static_cast<uint64_t>(gx + kEdgeOffset) | (static_cast<uint64_t>(gy + kEdgeOffset) << 20) |
         (static_cast<uint64_t>(gz + kEdgeOffset) << 40) | (static_cast<uint64_t>(axis) << 60);
}

}  // namespace

void TsdfOptions::Check() const {
  CheckLimits(*this);  // the field table's ranges (the documented ones, config/defaults.yaml)
  if (!(truncation_m >= 2.0 * voxel_size_m && truncation_m <= 100.0 * voxel_size_m))
    throw ConfigError("must be in [2, 100] * voxel_size_m (" + Str(voxel_size_m) + "), got " + Str(truncation_m),
                      "truncation_m");
  depth_filter.Check("depth_filter.");
  noise.Check("noise.");
  if (!(behind_full_weight_m >= 0.0))
    throw ConfigError("must be >= 0, got " + Str(behind_full_weight_m), "behind_full_weight_m");
  if (!(behind_full_weight_sigmas >= 0.0))
    throw ConfigError("must be >= 0, got " + Str(behind_full_weight_sigmas), "behind_full_weight_sigmas");
  if (!(max_behind_m > 0.0)) throw ConfigError("must be > 0, got " + Str(max_behind_m), "max_behind_m");
  if (!(max_weight >= 0.0)) throw ConfigError("must be >= 0 (0 = no cap), got " + Str(max_weight), "max_weight");
  if (!(min_weight > 0.0)) throw ConfigError("must be > 0, got " + Str(min_weight), "min_weight");
}

struct TsdfVolume::Impl {
  std::unordered_map<uint64_t, uint32_t> index;  // block key -> blocks[i]
  std::vector<std::unique_ptr<Block>> blocks;
  std::vector<uint64_t> keys;                   // keys[i] of blocks[i]
  std::vector<std::vector<uint64_t>> row_keys;  // per-frame scratch

  const Block* Find(uint64_t key) const {
    auto it = index.find(key);
    return it == index.end() ? nullptr : blocks[it->second].get();
  }
  // Voxel at global voxel coordinates, or null when its block is not allocated.
  bool Voxel(int64_t gx, int64_t gy, int64_t gz, const Block** b, int* local) const {
    const int64_t bx = FloorDiv(gx, kSide), by = FloorDiv(gy, kSide), bz = FloorDiv(gz, kSide);
    if (std::abs(bx) >= kMaxBlockCoord || std::abs(by) >= kMaxBlockCoord || std::abs(bz) >= kMaxBlockCoord)
      return false;
    *b = Find(PackKey(bx, by, bz));
    if (!*b) return false;
    *local = LocalIndex(static_cast<int>(gx - bx * kSide), static_cast<int>(gy - by * kSide),
                        static_cast<int>(gz - bz * kSide));
    return true;
  }
};

TsdfVolume::TsdfVolume(const TsdfOptions& options) : options_(options), impl_(new Impl) { options_.Check(); }
TsdfVolume::~TsdfVolume() = default;
TsdfVolume::TsdfVolume(TsdfVolume&&) noexcept = default;
TsdfVolume& TsdfVolume::operator=(TsdfVolume&&) noexcept = default;

size_t TsdfVolume::NumBlocks() const { return impl_->blocks.size(); }

size_t TsdfVolume::MemoryBytes() const {
  size_t bytes = sizeof(Impl) + impl_->blocks.size() * (sizeof(Block) + sizeof(void*) + sizeof(uint64_t));
  // unordered_map: one node (key, value, next pointer, cached hash) per block plus the bucket array.
  bytes +=
      impl_->index.size() * (sizeof(uint64_t) * 2 + sizeof(void*) * 2) + impl_->index.bucket_count() * sizeof(void*);
  for (const auto& r : impl_->row_keys) bytes += r.capacity() * sizeof(uint64_t);
  return bytes;
}

namespace {

// Camera rays and band of step 1 (which blocks a frame touches).
struct BandGeometry {
  int width = 0, height = 0;
  std::vector<float> xs, ys, xe, ye;  // normalised pixel-centre / left-edge coordinates per column and row
  Eigen::Matrix3f Rf;                 // world_from_cam rotation
  Eigen::Vector3f tf;                 // world_from_cam translation, m
  float inv_block_f = 0;              // 1 / block edge, 1/m
  float front_f = 0, behind_f = 0;    // band in front of / behind the measured depth, m
};

BandGeometry MakeBandGeometry(const Intrinsics& K, const Rigid3d& world_from_cam, const TsdfOptions& o) {
  BandGeometry g;
  g.width = K.width;
  g.height = K.height;
  const double trunc = o.truncation_m;
  const double block_m = o.voxel_size_m * kSide;
  const double inv_block = 1.0 / block_m;
  const double band_behind = std::min(o.max_behind_m, trunc);
  g.inv_block_f = static_cast<float>(inv_block);
  g.Rf = world_from_cam.R().cast<float>();
  g.tf = world_from_cam.translation.cast<float>();
  g.xs.resize(g.width + 1), g.ys.resize(g.height + 1), g.xe.resize(g.width + 1), g.ye.resize(g.height + 1);
  for (int u = 0; u < g.width; ++u) g.xs[u] = static_cast<float>((u - K.cx) / K.fx);
  for (int v = 0; v < g.height; ++v) g.ys[v] = static_cast<float>((v - K.cy) / K.fy);
  for (int u = 0; u <= g.width; ++u) g.xe[u] = static_cast<float>((u - 0.5 - K.cx) / K.fx);  // left pixel edges
  for (int v = 0; v <= g.height; ++v) g.ye[v] = static_cast<float>((v - 0.5 - K.cy) / K.fy);
  g.front_f = static_cast<float>(trunc);
  g.behind_f = static_cast<float>(band_behind);
  return g;
}

// Block keys of one row of tiles, repeats dropped by a small direct-mapped cache.
class BlockClaims {
 public:
  BlockClaims(float inv_block_f, std::vector<uint64_t>* keys)
      : inv_block_f_(inv_block_f), keys_(keys), recent_(kCache, kEmptyKey) {}
  // Claims the block range of n world points; false when it leaves the key range.
  bool ClaimRange(const Eigen::Vector3f* p, int n) {
    int64_t lo[3], hi[3];
    for (int k = 0; k < 3; ++k) {
      float mn = p[0][k], mx = p[0][k];
      for (int i = 1; i < n; ++i) {
        mn = std::min(mn, p[i][k]);
        mx = std::max(mx, p[i][k]);
      }
      lo[k] = FastFloor(mn * inv_block_f_);
      hi[k] = FastFloor(mx * inv_block_f_);
      if (lo[k] <= -kMaxBlockCoord || hi[k] >= kMaxBlockCoord) return false;
    }
    for (int64_t bz = lo[2]; bz <= hi[2]; ++bz)
      for (int64_t by = lo[1]; by <= hi[1]; ++by)
        for (int64_t bx = lo[0]; bx <= hi[0]; ++bx) {
          const uint64_t key = PackKey(bx, by, bz);
          uint64_t& slot = recent_[HashKey(key) & (kCache - 1)];
          if (slot == key) continue;
          slot = key;
          keys_->push_back(key);
        }
    return true;
  }

 private:
  static constexpr int kCache = 1024;
  float inv_block_f_;
  std::vector<uint64_t>* keys_;
  std::vector<uint64_t> recent_;
};

constexpr int kTile = 8;  // px, tile side of step 1

// Step 1 for the tiles of row ty: a tile whose depths span less than the truncation claims the
// blocks of the bounding box of its frustum slice (pixel edges, from min depth - truncation to max
// depth + max_behind), which covers every voxel that projects into the tile within the band; other
// tiles (depth edges, grazing surfaces) claim per pixel the bounding box of the two band ends
// along the ray. Returns the pixels whose band left the key range.
size_t ClaimTileRow(const cv::Mat& depth, const BandGeometry& g, int ty, std::vector<uint64_t>* keys) {
  keys->clear();
  BlockClaims claims(g.inv_block_f, keys);
  size_t out_of_range = 0;
  const int tiles_x = (g.width + kTile - 1) / kTile;
  const int v0 = ty * kTile, v1 = std::min(g.height, v0 + kTile);
  for (int tx = 0; tx < tiles_x; ++tx) {
    const int u0 = tx * kTile, u1 = std::min(g.width, u0 + kTile);
    float zmin = std::numeric_limits<float>::max(), zmax = 0.0f;
    for (int v = v0; v < v1; ++v) {
      const float* zrow = depth.ptr<float>(v);
      for (int u = u0; u < u1; ++u) {
        const float z = zrow[u];
        if (z == 0.0f) continue;
        zmin = std::min(zmin, z);
        zmax = std::max(zmax, z);
      }
    }
    if (zmax == 0.0f) continue;
    if (zmax - zmin <= g.front_f) {
      const float za = std::max(zmin - g.front_f, 1e-3f), zb = zmax + g.behind_f;
      Eigen::Vector3f p[8];
      int n = 0;
      for (float zz : {za, zb})
        for (int cu : {u0, u1})
          for (int cv : {v0, v1}) p[n++] = g.Rf * Eigen::Vector3f(g.xe[cu] * zz, g.ye[cv] * zz, zz) + g.tf;
      if (!claims.ClaimRange(p, 8)) ++out_of_range;
      continue;
    }
    for (int v = v0; v < v1; ++v) {
      const float* zrow = depth.ptr<float>(v);
      for (int u = u0; u < u1; ++u) {
        const float z = zrow[u];
        if (z == 0.0f) continue;
        // Along the unit ray, depth z is at range z * |ray|; the band ends are range -/+ margins.
        const Eigen::Vector3f ray(g.xs[u], g.ys[v], 1.0f);
        const float len = ray.norm();
        const Eigen::Vector3f dir = g.Rf * (ray / len);
        const float range = z * len;
        const Eigen::Vector3f p[2] = {g.tf + std::max(range - g.front_f, 0.0f) * dir,
                                      g.tf + (range + g.behind_f) * dir};
        if (!claims.ClaimRange(p, 2)) ++out_of_range;
      }
    }
  }
  return out_of_range;
}

// Constants of step 3 (the projective update of one block).
struct ProjectiveUpdate {
  double vs = 0;                      // voxel edge, m
  Eigen::Matrix3f Rt;                 // cam_from_world rotation
  Eigen::Vector3f cam_t, ax, ay, az;  // cam_from_world translation; one voxel step along world x, y, z (camera frame)
  float trunc_f = 0, behind_trunc = 0, behind_full = 0, behind_sigmas = 0, max_w = 0;
  bool depth_weighting = true;
  float s1 = 0, sig0 = 0, sigk = 0, zref = 0;  // depth noise model; s1 = sigma at 1 m
  float fx = 0, fy = 0, cx = 0, cy = 0, u_max = 0, v_max = 0;
  // Inverse variance of a depth z, relative to z = 1 m.
  float WeightAt(float z) const {
    const float d = z - zref;
    const float s = sig0 + sigk * d * d;
    return (s1 * s1) / (s * s);
  }
};

ProjectiveUpdate MakeProjectiveUpdate(const Intrinsics& K, const BandGeometry& g, const TsdfOptions& o) {
  ProjectiveUpdate p;
  p.vs = o.voxel_size_m;
  const double band_behind = std::min(o.max_behind_m, o.truncation_m);
  p.Rt = g.Rf.transpose();
  p.cam_t = -(p.Rt * g.tf);
  const float vsf = static_cast<float>(p.vs);
  p.ax = p.Rt.col(0) * vsf, p.ay = p.Rt.col(1) * vsf, p.az = p.Rt.col(2) * vsf;
  p.trunc_f = static_cast<float>(o.truncation_m);
  p.behind_trunc = static_cast<float>(band_behind);
  p.behind_full = static_cast<float>(std::min(o.behind_full_weight_m, band_behind));
  p.behind_sigmas = static_cast<float>(o.behind_full_weight_sigmas);
  p.max_w = static_cast<float>(o.max_weight);
  p.depth_weighting = o.depth_weighting;
  p.s1 = static_cast<float>(o.noise.SigmaM(1.0));
  p.sig0 = static_cast<float>(o.noise.sigma_base_m), p.sigk = static_cast<float>(o.noise.sigma_quadratic_per_m),
  p.zref = static_cast<float>(o.noise.z_ref_m);
  p.fx = static_cast<float>(K.fx), p.fy = static_cast<float>(K.fy);
  p.cx = static_cast<float>(K.cx), p.cy = static_cast<float>(K.cy);
  p.u_max = K.width - 0.5f, p.v_max = K.height - 0.5f;
  return p;
}

// Step 3 for one block (key): every voxel centre projected into the frame updates the voxel's
// tsdf, weight and colour. Camera-frame voxel centres are stepped incrementally from the block
// origin.
void UpdateBlock(const ProjectiveUpdate& p, uint64_t key, const cv::Mat& depth, const cv::Mat& color_bgr, Block* blk) {
  int64_t bx, by, bz;
  UnpackKey(key, &bx, &by, &bz);
  const double vs = p.vs;
  const Eigen::Vector3f origin_w((bx * kSide + 0.5) * vs, (by * kSide + 0.5) * vs, (bz * kSide + 0.5) * vs);
  const Eigen::Vector3f origin_c = p.Rt * origin_w + p.cam_t;
  for (int z = 0; z < kSide; ++z)
    for (int y = 0; y < kSide; ++y) {
      Eigen::Vector3f pc = origin_c + static_cast<float>(y) * p.ay + static_cast<float>(z) * p.az;
      for (int x = 0; x < kSide; ++x, pc += p.ax) {
        if (pc.z() <= 1e-4f) continue;
        const float inv_z = 1.0f / pc.z();
        const float xn = pc.x() * inv_z, yn = pc.y() * inv_z;
        const float uf = p.fx * xn + p.cx, vf = p.fy * yn + p.cy;
        if (!(uf >= -0.5f && vf >= -0.5f && uf < p.u_max && vf < p.v_max)) continue;
        const int u = static_cast<int>(uf + 0.5f), v = static_cast<int>(vf + 0.5f);
        const float d = depth.ptr<float>(v)[u];
        if (d == 0.0f) continue;
        const float ray_len = std::sqrt(1.0f + xn * xn + yn * yn);
        const float sdf = (d - pc.z()) * ray_len;
        if (sdf < -p.behind_trunc) continue;
        // Near the surface the observation is as good as the measured depth; a voxel well in
        // front of it (free space) is known to be empty about as well as a surface at the
        // voxel's own depth would be measured.
        float w = p.depth_weighting ? p.WeightAt(sdf < p.trunc_f ? d : pc.z()) : 1.0f;
        if (sdf < -p.behind_full) {
          // The full-weight zone covers behind_full_sigmas of this pixel's depth noise (along
          // the ray), so a noisy measurement is not down-weighted for falling short of the surface.
          const float dd = d - p.zref;
          const float full = std::min(p.behind_trunc,
                                      std::max(p.behind_full, p.behind_sigmas * (p.sig0 + p.sigk * dd * dd) * ray_len));
          if (sdf < -full) w *= (p.behind_trunc + sdf) / (p.behind_trunc - full);
        }
        if (!(w > 0.0f)) continue;
        const int i = LocalIndex(x, y, z);
        const float tsdf = std::min(1.0f, sdf / p.trunc_f);
        float w_new = blk->weight[i] + w;
        const float f = w / w_new;
        blk->tsdf[i] += f * (tsdf - blk->tsdf[i]);
        if (sdf < p.trunc_f) {
          const cv::Vec3b bgr = color_bgr.ptr<cv::Vec3b>(v)[u];
          float* c = blk->color[i];
          // Colour is averaged over near-surface observations only (free-space ones carry none).
          float cw = blk->color_weight[i] + w;
          const float fc = w / cw;
          if (p.max_w > 0.0f && cw > p.max_w) cw = p.max_w;
          blk->color_weight[i] = cw;
          c[0] += fc * (bgr[2] - c[0]);
          c[1] += fc * (bgr[1] - c[1]);
          c[2] += fc * (bgr[0] - c[2]);
        }
        if (p.max_w > 0.0f && w_new > p.max_w) w_new = p.max_w;
        blk->weight[i] = w_new;
      }
    }
}

}  // namespace

TsdfIntegrateStats TsdfVolume::Integrate(const cv::Mat& color_bgr, const cv::Mat& depth_m, const Intrinsics& K,
                                         const Rigid3d& world_from_cam) {
  CheckFusionFrame(color_bgr, depth_m, K);
  TsdfIntegrateStats stats;
  const cv::Mat depth = FilterDepth(depth_m, options_.depth_filter, &stats.filter);

  // 1. Blocks touched by the band [depth - truncation, depth + max_behind] of every valid pixel's
  // ray, per row of tiles of kTile x kTile pixels (ClaimTileRow); then all keys sorted and unique.
  const BandGeometry g = MakeBandGeometry(K, world_from_cam, options_);
  const int tiles_y = (K.height + kTile - 1) / kTile;
  auto& chunk_keys = impl_->row_keys;
  chunk_keys.resize(tiles_y);
  std::vector<size_t> out_of_range(tiles_y, 0);
#pragma omp parallel for schedule(dynamic, 1)
  for (int ty = 0; ty < tiles_y; ++ty) out_of_range[ty] = ClaimTileRow(depth, g, ty, &chunk_keys[ty]);
  for (size_t n : out_of_range) stats.out_of_range += n;
  std::vector<uint64_t> touched;
  {
    size_t total = 0;
    for (const auto& r : chunk_keys) total += r.size();
    touched.reserve(total);
    for (const auto& r : chunk_keys) touched.insert(touched.end(), r.begin(), r.end());
  }
  std::sort(touched.begin(), touched.end());
  touched.erase(std::unique(touched.begin(), touched.end()), touched.end());

  // 2. Allocate in key order (deterministic block indices).
  std::vector<Block*> work(touched.size());
  for (size_t i = 0; i < touched.size(); ++i) {
    auto it = impl_->index.find(touched[i]);
    if (it == impl_->index.end()) {
      it = impl_->index.emplace(touched[i], static_cast<uint32_t>(impl_->blocks.size())).first;
      impl_->blocks.emplace_back(new Block);
      impl_->keys.push_back(touched[i]);
      ++stats.blocks_allocated;
    }
    work[i] = impl_->blocks[it->second].get();
  }
  stats.blocks_touched = work.size();

  // 3. Projective update, one block per iteration.
  const ProjectiveUpdate pu = MakeProjectiveUpdate(K, g, options_);
#pragma omp parallel for schedule(dynamic, 4)
  for (long bi = 0; bi < static_cast<long>(work.size()); ++bi) UpdateBlock(pu, touched[bi], depth, color_bgr, work[bi]);
  ++num_frames_;
  return stats;
}

bool TsdfVolume::SignedDistanceAt(const Eigen::Vector3d& p, double* sdf_m) const {
  const double vs = options_.voxel_size_m;
  const Eigen::Vector3d g = p / vs - Eigen::Vector3d::Constant(0.5);
  const int64_t gx = static_cast<int64_t>(std::floor(g.x())), gy = static_cast<int64_t>(std::floor(g.y())),
                gz = static_cast<int64_t>(std::floor(g.z()));
  const double fx = g.x() - gx, fy = g.y() - gy, fz = g.z() - gz;
  double acc = 0;
  for (int c = 0; c < 8; ++c) {
    const int dx = c & 1, dy = (c >> 1) & 1, dz = (c >> 2) & 1;
    const Block* b;
    int li;
    if (!impl_->Voxel(gx + dx, gy + dy, gz + dz, &b, &li) || b->weight[li] < options_.min_weight) return false;
    const double w = (dx ? fx : 1 - fx) * (dy ? fy : 1 - fy) * (dz ? fz : 1 - fz);
    acc += w * b->tsdf[li];
  }
  *sdf_m = acc * options_.truncation_m;
  return true;
}

namespace {
struct MeshVertex {
  uint64_t key;  // edge key, or kEmptyKey for a polygon centre (never welded)
  float pos[3];
  float col[3];
};

// The 8 corner voxels of the cube at local (x, y, z) of block nb[0][0][0] (nb: the block and its
// +x / +y / +z neighbours, null when unallocated): tsdf values, colours and the inside mask. False
// when a corner is unallocated or unobserved (weight below min_w).
bool CubeCorners(const Block* const nb[2][2][2], int x, int y, int z, float min_w, float val[8], const float* col[8],
                 int* mask) {
  *mask = 0;
  for (int c = 0; c < 8; ++c) {
    const int cx = x + (c & 1), cy = y + ((c >> 1) & 1), cz = z + ((c >> 2) & 1);
    const Block* b = nb[cz >= kSide][cy >= kSide][cx >= kSide];
    if (!b) return false;
    const int li = LocalIndex(cx % kSide, cy % kSide, cz % kSide);
    if (b->weight[li] < min_w) return false;
    val[c] = b->tsdf[li];
    col[c] = b->color[li];
    if (val[c] < 0.0f) *mask |= 1 << c;
  }
  return true;
}

// Marching cubes over block (bx, by, bz): the corners of its triangles, three per triangle, into
// out (world positions in m, colours interpolated along the edges).
void BlockTriangles(const Block* const nb[2][2][2], int64_t bx, int64_t by, int64_t bz, float vs, float min_w,
                    std::vector<MeshVertex>* out) {
  const auto& table = MarchingCubesTable();
  for (int z = 0; z < kSide; ++z)
    for (int y = 0; y < kSide; ++y)
      for (int x = 0; x < kSide; ++x) {
        float val[8];
        const float* col[8];
        int mask = 0;
        if (!CubeCorners(nb, x, y, z, min_w, val, col, &mask) || mask == 0 || mask == 255) continue;
        const McCase& mc = table.cases[mask];
        const int64_t gx = bx * kSide + x, gy = by * kSide + y, gz = bz * kSide + z;
        MeshVertex edge_vertex[12];
        bool have[12] = {false};
        auto vertex_of_edge = [&](int e) -> const MeshVertex& {
          if (!have[e]) {
            const int c0 = table.edge_corner[e], axis = table.edge_axis[e];
            const int c1 = c0 | (1 << axis);
            const float a = val[c0], b = val[c1];
            const float s = a / (a - b);  // signs differ, so a != b
            MeshVertex& mv = edge_vertex[e];
            const int64_t ex = gx + (c0 & 1), ey = gy + ((c0 >> 1) & 1), ez = gz + ((c0 >> 2) & 1);
            mv.key = EdgeKey(ex, ey, ez, axis);
            mv.pos[0] = (static_cast<float>(ex) + 0.5f) * vs;
            mv.pos[1] = (static_cast<float>(ey) + 0.5f) * vs;
            mv.pos[2] = (static_cast<float>(ez) + 0.5f) * vs;
            mv.pos[axis] += s * vs;
            for (int k = 0; k < 3; ++k) mv.col[k] = col[c0][k] + s * (col[c1][k] - col[c0][k]);
            have[e] = true;
          }
          return edge_vertex[e];
        };
        MeshVertex centre[4];
        for (int p = 0; p < mc.num_polygons; ++p) {
          bool needed = false;
          for (int ti = 0; ti < mc.num_triangles; ++ti)
            if (mc.triangle_polygon[ti] == p && mc.triangles[ti][0] == kCentroid) needed = true;
          if (!needed) continue;
          MeshVertex& cv = centre[p];
          cv.key = kEmptyKey;
          for (int k = 0; k < 3; ++k) cv.pos[k] = cv.col[k] = 0.0f;
          const int n = mc.polygon_size[p];
          for (int j = 0; j < n; ++j) {
            const MeshVertex& ev = vertex_of_edge(mc.polygon_edges[p][j]);
            for (int k = 0; k < 3; ++k) {
              cv.pos[k] += ev.pos[k] / n;
              cv.col[k] += ev.col[k] / n;
            }
          }
        }
        for (int ti = 0; ti < mc.num_triangles; ++ti)
          for (int j = 0; j < 3; ++j) {
            const int id = mc.triangles[ti][j];
            out->push_back(id == kCentroid ? centre[mc.triangle_polygon[ti]] : vertex_of_edge(id));
          }
      }
}

// Serial weld of the blocks' triangle corners, in block order (an edge vertex once, polygon
// centres never); then area-weighted unit normals (triangles face positive tsdf, free space) and
// rounded colours.
TriangleMesh WeldMesh(const std::vector<std::vector<MeshVertex>>& per_block) {
  TriangleMesh mesh;
  std::unordered_map<uint64_t, int32_t> weld;
  std::vector<Eigen::Vector3f> col_sum;
  for (const auto& corners : per_block) {
    for (size_t i = 0; i + 2 < corners.size(); i += 3) {
      std::array<int32_t, 3> tri;
      for (int j = 0; j < 3; ++j) {
        const MeshVertex& mv = corners[i + j];
        int32_t idx;
        auto add = [&]() {
          mesh.vertices.emplace_back(mv.pos[0], mv.pos[1], mv.pos[2]);
          col_sum.emplace_back(mv.col[0], mv.col[1], mv.col[2]);
          return static_cast<int32_t>(mesh.vertices.size() - 1);
        };
        if (mv.key == kEmptyKey) {
          idx = add();
        } else {
          auto it = weld.find(mv.key);
          if (it == weld.end()) {
            idx = add();
            weld.emplace(mv.key, idx);
          } else {
            idx = it->second;
          }
        }
        tri[j] = idx;
      }
      mesh.triangles.push_back(tri);
    }
  }
  // Area-weighted vertex normals.
  mesh.normals.assign(mesh.vertices.size(), Eigen::Vector3f::Zero());
  for (const auto& tri : mesh.triangles) {
    const Eigen::Vector3f n =
        (mesh.vertices[tri[1]] - mesh.vertices[tri[0]]).cross(mesh.vertices[tri[2]] - mesh.vertices[tri[0]]);
    for (int j = 0; j < 3; ++j) mesh.normals[tri[j]] += n;
  }
  for (auto& n : mesh.normals) {
    const float len = n.norm();
    n = len > 0 ? Eigen::Vector3f(n / len) : Eigen::Vector3f::Zero();
  }
  mesh.colors_rgb.resize(mesh.vertices.size());
  for (size_t i = 0; i < col_sum.size(); ++i)
    for (int k = 0; k < 3; ++k)
      mesh.colors_rgb[i][k] = static_cast<uint8_t>(std::clamp(std::lround(col_sum[i][k]), 0l, 255l));
  return mesh;
}

}  // namespace

TriangleMesh TsdfVolume::ExtractMesh() const {
  std::vector<uint32_t> order(impl_->keys.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<uint32_t>(i);
  std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return impl_->keys[a] < impl_->keys[b]; });

  const float vs = static_cast<float>(options_.voxel_size_m);
  const float min_w = static_cast<float>(options_.min_weight);
  // Per block: triangle corners, three MeshVertex entries per triangle.
  std::vector<std::vector<MeshVertex>> per_block(order.size());
#pragma omp parallel for schedule(dynamic, 4)
  for (long oi = 0; oi < static_cast<long>(order.size()); ++oi) {
    const uint64_t key = impl_->keys[order[oi]];
    int64_t bx, by, bz;
    UnpackKey(key, &bx, &by, &bz);
    const Block* nb[2][2][2];
    for (int dz = 0; dz < 2; ++dz)
      for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx)
          nb[dz][dy][dx] =
              (dx | dy | dz) ? impl_->Find(PackKey(bx + dx, by + dy, bz + dz)) : impl_->blocks[order[oi]].get();
    BlockTriangles(nb, bx, by, bz, vs, min_w, &per_block[oi]);
  }
  return WeldMesh(per_block);
}

PointCloud TsdfVolume::ExtractPoints() const {
  TriangleMesh mesh = ExtractMesh();
  PointCloud cloud;
  cloud.points = std::move(mesh.vertices);
  cloud.normals = std::move(mesh.normals);
  cloud.colors_rgb = std::move(mesh.colors_rgb);
  return cloud;
}

}  // namespace recon
