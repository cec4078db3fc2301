#include "pipeline/io/frame_index.h"

#include "pipeline/core/error.h"
#include "pipeline/io/artifact.h"
#include "pipeline/io/color_image.h"
#include "pipeline/io/depth_cache.h"
#include "pipeline/io/exr_depth.h"
#include "pipeline/io/file_util.h"

namespace recon {

static const char kMagic[8] = {'R', 'C', 'F', 'R', 'A', 'M', 'E', 'S'};

const char* ToString(FrameStatus s) {
  switch (s) {
    case FrameStatus::kOk:
      return "ok";
    case FrameStatus::kMissingColor:
      return "missing_color";
    case FrameStatus::kMissingDepth:
      return "missing_depth";
    case FrameStatus::kCorruptColor:
      return "corrupt_color";
    case FrameStatus::kCorruptDepth:
      return "corrupt_depth";
    case FrameStatus::kNoValidDepth:
      return "no_valid_depth";
    case FrameStatus::kSizeMismatch:
      return "size_mismatch";
  }
  return "unknown";
}

std::vector<const FrameEntry*> FrameIndex::OkFrames() const {
  std::vector<const FrameEntry*> out;
  for (const auto& f : frames)
    if (f.ok()) out.push_back(&f);
  return out;
}

std::string WriteFrameIndex(const std::string& path, const FrameIndex& idx) {
  ArtifactWriter w(kMagic, kFrameIndexVersion);
  w.PutString(idx.session);
  const Intrinsics& k = idx.intrinsics;
  w.Put<int32_t>(k.width);
  w.Put<int32_t>(k.height);
  for (double v : {k.fx, k.fy, k.cx, k.cy}) w.Put<double>(v);
  for (double d : k.distortion) w.Put<double>(d);
  w.Put<double>(idx.timing.colour_readout_s);
  w.Put<double>(idx.timing.depth_readout_s);
  w.Put<double>(idx.noise.pixel_sigma_px);
  w.Put<double>(idx.noise.depth_sigma_coeff_per_m);
  w.Put<double>(idx.noise.depth_sigma_min_m);
  for (const auto& f : idx.frames) {
    w.Put<uint32_t>(f.id);
    w.Put<int64_t>(f.timestamp_ns);
    w.Put<int64_t>(f.depth_timestamp_ns);
    w.Put<uint8_t>(static_cast<uint8_t>(f.status));
    w.Put<uint8_t>(f.has_pose ? 1 : 0);
    const Eigen::Vector3d& t = f.world_from_cam.translation;
    const Eigen::Quaterniond& q = f.world_from_cam.rotation;
    for (double v : {t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w()}) w.Put<double>(v);
    w.PutString(f.color_file);
    w.PutString(f.depth_file);
    w.PutString(f.content_digest);
    w.Put<uint32_t>(f.valid_depth_pixels);
    w.Put<float>(f.median_depth_m);
  }
  return w.WriteTo(path, idx.frames.size());
}

FrameIndex ReadFrameIndex(const std::string& path) {
  ArtifactReader r(path, kMagic, kFrameIndexVersion);
  FrameIndex idx;
  idx.session = r.GetString();
  Intrinsics& k = idx.intrinsics;
  k.width = r.Get<int32_t>();
  k.height = r.Get<int32_t>();
  k.fx = r.Get<double>();
  k.fy = r.Get<double>();
  k.cx = r.Get<double>();
  k.cy = r.Get<double>();
  for (double& d : k.distortion) d = r.Get<double>();
  if (r.version() >= 2) {
    idx.timing.colour_readout_s = r.Get<double>();
    idx.timing.depth_readout_s = r.Get<double>();
    idx.noise.pixel_sigma_px = r.Get<double>();
    idx.noise.depth_sigma_coeff_per_m = r.Get<double>();
    idx.noise.depth_sigma_min_m = r.Get<double>();
  }
  if (k.width <= 0 || k.height <= 0 || !(k.fx > 0) || !(k.fy > 0))
    throw InputError(path, "corrupt: invalid intrinsics in the header");
  for (uint64_t i = 0; i < r.record_count(); ++i) {
    FrameEntry f;
    f.id = r.Get<uint32_t>();
    f.timestamp_ns = r.Get<int64_t>();
    f.depth_timestamp_ns = r.version() >= 2 ? r.Get<int64_t>() : f.timestamp_ns;
    const uint8_t st = r.Get<uint8_t>();
    if (st > static_cast<uint8_t>(FrameStatus::kSizeMismatch))
      throw InputError(path, "corrupt: frame " + std::to_string(i) + " has unknown status " + std::to_string(st));
    f.status = static_cast<FrameStatus>(st);
    f.has_pose = r.Get<uint8_t>() != 0;
    double v[7];
    for (double& x : v) x = r.Get<double>();
    f.world_from_cam = Rigid3d(Eigen::Quaterniond(v[6], v[3], v[4], v[5]), Eigen::Vector3d(v[0], v[1], v[2]));
    f.color_file = r.GetString();
    f.depth_file = r.GetString();
    f.content_digest = r.GetString();
    f.valid_depth_pixels = r.Get<uint32_t>();
    f.median_depth_m = r.Get<float>();
    idx.frames.push_back(std::move(f));
  }
  r.ExpectEnd();
  return idx;
}

Frame LoadExtractedFrame(const std::string& stage_dir, const FrameIndex& index, const FrameEntry& e) {
  Frame f;
  f.id = e.id;
  f.timestamp_ns = e.timestamp_ns;
  f.depth_timestamp_ns = e.depth_timestamp_ns;
  f.intrinsics = index.intrinsics;
  if (e.has_pose) f.world_from_cam = e.world_from_cam;
  const std::string cpath = JoinPath(stage_dir, e.color_file);
  if (!FileExists(cpath)) throw InputError(cpath, "missing extracted colour image (rerun extract_frames)");
  f.color = ReadColorImage(cpath);
  f.depth_m = LoadExtractedDepth(stage_dir, e);
  if (f.depth_m.size() != f.color.size())
    throw InputError(JoinPath(stage_dir, e.depth_file), "depth size differs from the colour image");
  return f;
}

cv::Mat LoadExtractedDepth(const std::string& stage_dir, const FrameEntry& e) {
  return ReadDepthExrCached(JoinPath(stage_dir, e.depth_file));
}

}  // namespace recon
