#include "pipeline/registration/scan_pair.h"

#include <algorithm>

namespace recon {

ScanPairResult RegisterScanPair(const RegistrationCloud& a, const RegistrationCloud& b, const Rigid3d& b_from_a_guess,
                                const IcpOptions& icp, const std::vector<double>& radii_m) {
  ScanPairResult out;
  out.icp.target_from_source = b_from_a_guess;
  if (radii_m.empty()) {
    out.icp.status = "failed";
    return out;
  }
  IcpOptions o = icp;
  o.max_correspondence_distance_m = radii_m.front();
  out.reversed =
      ScoreAlignment(b, a, b_from_a_guess.Inverse(), o).fitness > ScoreAlignment(a, b, b_from_a_guess, o).fitness;
  const RegistrationCloud& src = out.reversed ? b : a;
  const RegistrationCloud& dst = out.reversed ? a : b;
  Rigid3d dst_from_src = out.reversed ? b_from_a_guess.Inverse() : b_from_a_guess;
  IcpResult last;
  for (double r : radii_m) {
    o.max_correspondence_distance_m = r;
    last = RefineIcp(src, dst, dst_from_src, o);
    dst_from_src = last.target_from_source;
  }
  const Rigid3d b_from_a = out.reversed ? dst_from_src.Inverse() : dst_from_src;
  const bool reversed = out.reversed;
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
