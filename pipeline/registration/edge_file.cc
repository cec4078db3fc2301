#include "pipeline/registration/edge_file.h"

#include "pipeline/core/error.h"
#include "pipeline/io/artifact.h"

namespace recon {

static const char kMagic[8] = {'R', 'C', 'E', 'D', 'G', 'E', 'S', '1'};

std::string WriteEdgeFile(const std::string& path, const std::vector<PairEdge>& edges) {
  ArtifactWriter w(kMagic, kEdgeFileVersion);
  for (const PairEdge& e : edges) {
    w.Put<uint32_t>(e.pair.i);
    w.Put<uint32_t>(e.pair.j);
    w.Put<uint8_t>(e.ok ? 1 : 0);
    w.PutString(e.reason);
    w.PutString(e.method);
    const Eigen::Vector3d& t = e.j_from_i.translation;
    const Eigen::Quaterniond& q = e.j_from_i.rotation;
    for (double v : {t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w()}) w.Put<double>(v);
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) w.Put<double>(e.information(r, c));
    w.Put<double>(e.fitness);
    w.Put<double>(e.inlier_rmse_m);
    w.Put<int32_t>(e.iterations);
    w.Put<uint8_t>(e.converged ? 1 : 0);
    w.Put<int32_t>(e.correspondences);
    w.Put<int32_t>(e.inliers);
  }
  return w.WriteTo(path, edges.size());
}

std::vector<PairEdge> ReadEdgeFile(const std::string& path) {
  ArtifactReader r(path, kMagic, kEdgeFileVersion);
  // Per edge at least: i, j, ok, two string lengths, pose (7), information (36), fitness, rmse,
  // iterations, converged, correspondences, inliers.
  constexpr size_t kMinEdgeBytes = 4 + 4 + 1 + 4 + 4 + 8 * 7 + 8 * 36 + 8 + 8 + 4 + 1 + 4 + 4;
  std::vector<PairEdge> edges(r.RecordCount(kMinEdgeBytes));
  for (PairEdge& e : edges) {
    e.pair.i = r.Get<uint32_t>();
    e.pair.j = r.Get<uint32_t>();
    e.ok = r.Get<uint8_t>() != 0;
    e.reason = r.GetString();
    e.method = r.GetString();
    double v[7];
    for (double& x : v) x = r.Get<double>();
    e.j_from_i = Rigid3d(Eigen::Quaterniond(v[6], v[3], v[4], v[5]), Eigen::Vector3d(v[0], v[1], v[2]));
    for (int row = 0; row < 6; ++row)
      for (int c = 0; c < 6; ++c) e.information(row, c) = r.Get<double>();
    e.fitness = r.Get<double>();
    e.inlier_rmse_m = r.Get<double>();
    e.iterations = r.Get<int32_t>();
    e.converged = r.Get<uint8_t>() != 0;
    e.correspondences = r.Get<int32_t>();
    e.inliers = r.Get<int32_t>();
    if (e.pair.i >= e.pair.j) throw InputError(path, "corrupt: edge with i >= j");
  }
  r.ExpectEnd();
  return edges;
}

}  // namespace recon
