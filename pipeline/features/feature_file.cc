#include "pipeline/features/feature_file.h"

#include <fmt/format.h>

#include <cstdio>

#include "pipeline/core/error.h"
#include "pipeline/core/memory_budget.h"
#include "pipeline/io/artifact.h"

namespace recon {

static const char kMagic[8] = {'R', 'C', 'F', 'E', 'A', 'T', '0', '1'};

std::string FeatureFileName(frame_id_t id) { return fmt::format("{:06}.feat", id); }

std::string WriteFeatureFile(const std::string& path, const FeatureFile& f) {
  const FeatureSet& fs = f.features;
  RECON_CHECK(fs.has_depth());
  RECON_CHECK(fs.descriptors.rows == static_cast<int>(fs.size()));
  ArtifactWriter w(kMagic, kFeatureFileVersion);
  w.PutString(f.cache_key);
  w.Put<uint32_t>(f.frame_id);
  w.PutString(fs.detector);
  w.Put<uint8_t>(static_cast<uint8_t>(fs.kind));
  w.Put<uint32_t>(static_cast<uint32_t>(fs.descriptors.cols));
  for (size_t i = 0; i < fs.size(); ++i) {
    const Keypoint& k = fs.keypoints[i];
    for (float v : {k.x, k.y, k.size, k.angle_deg, k.response}) w.Put<float>(v);
    w.Put<int16_t>(k.octave);
    w.Put<int8_t>(k.laplacian_sign);
    w.Put<float>(fs.depth_m[i]);
    for (int c = 0; c < 3; ++c) w.Put<float>(fs.points_cam[i][c]);
  }
  if (!fs.descriptors.empty()) {
    const cv::Mat d = fs.descriptors.isContinuous() ? fs.descriptors : fs.descriptors.clone();
    w.PutBytes(d.data, d.total() * d.elemSize());
  }
  return w.WriteTo(path, fs.size());
}

FeatureFile ReadFeatureFile(const std::string& path, bool with_descriptors) {
  ArtifactReader r(path, kMagic, kFeatureFileVersion);
  FeatureFile f;
  f.cache_key = r.GetString();
  f.frame_id = r.Get<uint32_t>();
  FeatureSet& fs = f.features;
  fs.detector = r.GetString();
  const uint8_t kind = r.Get<uint8_t>();
  if (kind > 1) throw InputError(path, "corrupt: unknown descriptor kind " + std::to_string(kind));
  fs.kind = static_cast<DescriptorKind>(kind);
  const uint32_t cols = r.Get<uint32_t>();
  if (cols > 4096) throw InputError(path, "corrupt: implausible descriptor size " + std::to_string(cols));
  const int elem = fs.kind == DescriptorKind::kFloat32 ? 4 : 1;
  // Per keypoint: x, y, size, angle, response, octave, laplacian sign, depth, point, descriptor.
  const uint64_t n = r.RecordCount(5 * 4 + 2 + 1 + 4 + 3 * 4 + static_cast<size_t>(cols) * elem);
  RequireMemory(n * (sizeof(Keypoint) + 4 + 12 + (with_descriptors ? size_t(cols) * elem : 0)),
                "reading the " + std::to_string(n) + " features of " + path);
  fs.keypoints.resize(n);
  fs.depth_m.resize(n);
  fs.points_cam.resize(n);
  for (uint64_t i = 0; i < n; ++i) {
    Keypoint& k = fs.keypoints[i];
    k.x = r.Get<float>();
    k.y = r.Get<float>();
    k.size = r.Get<float>();
    k.angle_deg = r.Get<float>();
    k.response = r.Get<float>();
    k.octave = r.Get<int16_t>();
    k.laplacian_sign = r.Get<int8_t>();
    fs.depth_m[i] = r.Get<float>();
    for (int c = 0; c < 3; ++c) fs.points_cam[i][c] = r.Get<float>();
  }
  const int type = fs.kind == DescriptorKind::kFloat32 ? CV_32F : CV_8U;
  fs.descriptors = cv::Mat(with_descriptors ? static_cast<int>(n) : 0, static_cast<int>(cols), type);
  const size_t descriptor_bytes = static_cast<size_t>(n) * cols * CV_ELEM_SIZE(type);
  if (with_descriptors)
    r.GetBytes(fs.descriptors.data, descriptor_bytes);
  else
    r.Skip(descriptor_bytes);
  r.ExpectEnd();
  return f;
}

std::string ReadFeatureCacheKey(const std::string& path) {
  ArtifactReader r(path, kMagic, kFeatureFileVersion);
  return r.GetString();
}

}  // namespace recon
