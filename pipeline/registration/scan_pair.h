// Two laser scans registered from an initial guess (align_pairs' laser path): ICP (icp.h) over a
// coarse-to-fine schedule of correspondence radii, each stage from the previous one's result.
//
// Direction: a scan taken further along a corridor or out of a room covers only part of the
// other, and its points without a counterpart pull a coarse-radius ICP towards the motionless
// (degenerate) solution. So the source of the ICP is the scan the other covers better: the one
// with the larger inlier fraction at the first radius under the guess (ties: a).
// Score: fitness is the larger of the two directions' inlier fractions at the last radius (how
// much of the better-covered scan the other explains: the same for (a, b) and (b, a)); inlier RMSE
// and the information matrix are those of a -> b at the last radius (b_from_a convention).
// Frames: a and b in their own sensor frames, metres; result target_from_source = b_from_a.
// Thread safe; single-threaded; never throws on bad geometry (see RefineIcp).
#pragma once

#include <vector>

#include "pipeline/core/types.h"
#include "pipeline/registration/cloud.h"
#include "pipeline/registration/icp.h"

namespace recon {

struct ScanPairResult {
  IcpResult icp;            // b_from_a, score as above; status and iterations of the last stage
  bool reversed = false;    // the ICP ran b -> a (b was the better-covered scan)
  double fitness_ab = 0.0;  // inlier fraction of a's points in b at the last radius
  double fitness_ba = 0.0;  // of b's points in a
};

// radii_m: coarse to fine, each > 0 (at least one); icp.max_correspondence_distance_m is replaced by
// each radius in turn.
ScanPairResult RegisterScanPair(const RegistrationCloud& a, const RegistrationCloud& b, const Rigid3d& b_from_a_guess,
                                const IcpOptions& icp, const std::vector<double>& radii_m);

// The source rule above: true when b is the better-covered scan under b_from_a (b's inlier fraction
// in a within icp.max_correspondence_distance_m is the larger; ties: false, a is the source).
bool BIsBetterCovered(const RegistrationCloud& a, const RegistrationCloud& b, const Rigid3d& b_from_a,
                      const IcpOptions& icp);

// RegisterScanPair with the direction given (reversed: b is the source), e.g. kept from an earlier
// call on the same pair so that repeated registrations of it do not flip between two minima.
ScanPairResult RegisterScanPairDirected(const RegistrationCloud& a, const RegistrationCloud& b,
                                        const Rigid3d& b_from_a_guess, const IcpOptions& icp,
                                        const std::vector<double>& radii_m, bool reversed);

// The score above for a registered pair (shared with optim/scan_registration.h's relaxation, so both
// judge overlap alike): a -> b and b -> a at b_from_a within icp.max_correspondence_distance_m;
// icp = a -> b's score (inlier RMSE, information) with fitness the larger of both directions, and
// status, converged and iterations taken from fit (the ICP that produced b_from_a). reversed: false.
ScanPairResult ScoreScanPair(const RegistrationCloud& a, const RegistrationCloud& b, const Rigid3d& b_from_a,
                             const IcpOptions& icp, const IcpResult& fit);

}  // namespace recon
