#include "pipeline/registration/scan_pair.h"

#include <algorithm>

namespace recon {

bool BIsBetterCovered(const RegistrationCloud& a, const RegistrationCloud& b, const Rigid3d& b_from_a,
                      const IcpOptions& icp) {
  return ScoreAlignment(b, a, b_from_a.Inverse(), icp).fitness > ScoreAlignment(a, b, b_from_a, icp).fitness;
}

ScanPairResult RegisterScanPair(const RegistrationCloud& a, const RegistrationCloud& b, const Rigid3d& b_from_a_guess,
                                const IcpOptions& icp, const std::vector<double>& radii_m) {
  if (radii_m.empty()) return RegisterScanPairDirected(a, b, b_from_a_guess, icp, radii_m, false);
  IcpOptions o = icp;
  o.max_correspondence_distance_m = radii_m.front();
  return RegisterScanPairDirected(a, b, b_from_a_guess, icp, radii_m, BIsBetterCovered(a, b, b_from_a_guess, o));
}

ScanPairResult RegisterScanPairDirected(const RegistrationCloud& a, const RegistrationCloud& b,
                                        const Rigid3d& b_from_a_guess, const IcpOptions& icp,
                                        const std::vector<double>& radii_m, bool reversed) {
  ScanPairResult out;
  out.icp.target_from_source = b_from_a_guess;
  if (radii_m.empty()) {
    out.icp.status = "failed";
    return out;
  }
  IcpOptions o = icp;
  const RegistrationCloud& src = reversed ? b : a;
  const RegistrationCloud& dst = reversed ? a : b;
  Rigid3d dst_from_src = reversed ? b_from_a_guess.Inverse() : b_from_a_guess;
  IcpResult last;
  for (double r : radii_m) {
    o.max_correspondence_distance_m = r;
    last = RefineIcp(src, dst, dst_from_src, o);
    dst_from_src = last.target_from_source;
  }
  const Rigid3d b_from_a = reversed ? dst_from_src.Inverse() : dst_from_src;
  out = ScoreScanPair(a, b, b_from_a, o, last);  // at the last radius
  out.reversed = reversed;
  return out;
}

ScanPairResult ScoreScanPair(const RegistrationCloud& a, const RegistrationCloud& b, const Rigid3d& b_from_a,
                             const IcpOptions& icp, const IcpResult& fit) {
  ScanPairResult out;
  out.icp = ScoreAlignment(a, b, b_from_a, icp);
  out.fitness_ab = out.icp.fitness;
  out.fitness_ba = ScoreAlignment(b, a, b_from_a.Inverse(), icp).fitness;
  out.icp.fitness = std::max(out.fitness_ab, out.fitness_ba);
  out.icp.status = fit.status;
  out.icp.converged = fit.converged;
  out.icp.iterations = fit.iterations;
  return out;
}

}  // namespace recon
