#include "pipeline/correspondence/corr_file.h"

#include <fmt/format.h>

#include <cstdio>

#include "pipeline/core/error.h"
#include "pipeline/io/artifact.h"

namespace recon {

static const char kMagic[8] = {'R', 'C', 'C', 'O', 'R', 'R', '0', '1'};

std::vector<int> PairCorrespondences::Kept() const {
  std::vector<int> k;
  for (size_t i = 0; i < reasons.size(); ++i)
    if (reasons[i] == RejectReason::kKept) k.push_back(static_cast<int>(i));
  return k;
}

std::string CorrFileName(const FramePair& p) { return fmt::format("{:06}_{:06}.corr", p.i, p.j); }

std::string WriteCorrFile(const std::string& path, const PairCorrespondences& c) {
  RECON_CHECK(c.matches.size() == c.reasons.size());
  ArtifactWriter w(kMagic, kCorrFileVersion);
  w.Put<uint32_t>(c.pair.i);
  w.Put<uint32_t>(c.pair.j);
  w.Put<uint8_t>(static_cast<uint8_t>(c.status));
  w.Put<uint8_t>(c.has_transform ? 1 : 0);
  const Eigen::Vector3d& t = c.j_from_i.translation;
  const Eigen::Quaterniond& q = c.j_from_i.rotation;
  for (double v : {t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w()}) w.Put<double>(v);
  for (size_t k = 0; k < c.matches.size(); ++k) {
    w.Put<int32_t>(c.matches[k].s);
    w.Put<int32_t>(c.matches[k].t);
    w.Put<float>(c.matches[k].distance);
    w.Put<uint8_t>(static_cast<uint8_t>(c.reasons[k]));
  }
  return w.WriteTo(path, c.matches.size());
}

PairCorrespondences ReadCorrFile(const std::string& path) {
  ArtifactReader r(path, kMagic, kCorrFileVersion);
  PairCorrespondences c;
  c.pair.i = r.Get<uint32_t>();
  c.pair.j = r.Get<uint32_t>();
  const uint8_t st = r.Get<uint8_t>();
  if (st > static_cast<uint8_t>(PairStatus::kTooFewInliers))
    throw InputError(path, "corrupt: unknown pair status " + std::to_string(st));
  c.status = static_cast<PairStatus>(st);
  c.has_transform = r.Get<uint8_t>() != 0;
  double v[7];
  for (double& x : v) x = r.Get<double>();
  c.j_from_i = Rigid3d(Eigen::Quaterniond(v[6], v[3], v[4], v[5]), Eigen::Vector3d(v[0], v[1], v[2]));
  const uint64_t n = r.RecordCount(4 + 4 + 4 + 1);  // s, t, distance, reason per match
  c.matches.resize(n);
  c.reasons.resize(n);
  for (uint64_t k = 0; k < n; ++k) {
    c.matches[k].s = r.Get<int32_t>();
    c.matches[k].t = r.Get<int32_t>();
    c.matches[k].distance = r.Get<float>();
    const uint8_t reason = r.Get<uint8_t>();
    if (reason >= kNumRejectReasons) throw InputError(path, "corrupt: unknown reject reason " + std::to_string(reason));
    c.reasons[k] = static_cast<RejectReason>(reason);
  }
  r.ExpectEnd();
  return c;
}

}  // namespace recon
