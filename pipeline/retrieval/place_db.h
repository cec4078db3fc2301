// Place recognition on 3-D laser scans (seed 004, Zhuang et al.): a database of scenes, a global
// feature that ranks the database for a query, and the verification of the ranked candidates in
// order (matching, quadruple RANSAC + GOODSAC + K-means, score S), stopping at the first accepted.
// The RGB-D loop search (place_recognition.h, loop_verification.h) is the same idea on pinhole
// keyframes; this file reuses its score S (loop_score.h) and the correspondence module.
//
// A scene: one laser frame (organised range image, sensor frame, metres): SURF features of its
// 8-bit bearing-angle image, each with the 3-D point of its pixel (the beam times the range), the
// scene's maximal range (D_max of S) and two global features:
//  - Area (eqs. 4-6): per 2-D scan line i (an image row), a_i = 1/2 sin(alpha) sum_j r_ij r_i,j+1
//    over neighbouring returns j, j+1 of the line (the fan's covered area, m^2); Area = max_i a_i.
//    alpha = the scan's angular resolution: the median angle between neighbouring beams of a row
//    (both with a return), measured on the scan itself.
//  - Scan Context (Kim and Kim 2018; does not depend on the scan-line structure): the returns in a
//    polar grid of the horizontal plane (up axis given), rings of equal width out to
//    context_max_radius_m, sectors of equal azimuth; a cell holds the highest return above the
//    scan's lowest return (m, 0 = empty). Distance: min over sector shifts (yaw) of the mean
//    (1 - cosine) of the sector columns occupied in both. Ring key = occupied share of each ring
//    (yaw invariant): candidates are preselected by ring-key distance, then ordered by Scan Context
//    distance.
//    Translation: Scan Context is not invariant to moving the scanner (a ring is a distance from it).
//    With context_augment_step_m > 0 a scene also holds the Scan Contexts of its own returns seen
//    from virtual scanners on a horizontal grid around it (Scan Context++'s augmentation; occlusion
//    is not modelled); a scene's ranking distance is the minimum over its contexts.
// Ranking (kArea): scenes by |Area_query - Area_scene| ascending (ties: lower scene index), from a
// sorted index (O(log n) plus the candidates taken). A scene with the query's session and frame is
// never a candidate (a query never matches itself).
// Verification of candidate c for query q: descriptors matched (matching.h; query = source),
// correspondences q point -> c point, EstimateRigidRansac (paper method, residual scale none, the
// paper's kept set), then S of the RANSAC transform over all correspondences (loop_score.h,
// D_max = the candidate's maximal range); accepted when S >= score.accept_threshold.
// Determinism: the RANSAC seed is mixed from (seed, query index, candidate index). Thread safety:
// a built database is immutable; Query is const. Errors: bad options throw ConfigError naming
// "places.<field>"; unreadable or corrupt database files InputError naming the file.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pipeline/config/options.h"
#include "pipeline/core/types.h"
#include "pipeline/correspondence/matching.h"
#include "pipeline/correspondence/ransac.h"
#include "pipeline/features/detector.h"
#include "pipeline/retrieval/loop_score.h"

namespace recon {

enum class PlaceRanking : uint8_t { kArea = 0, kScanContext = 1 };
const char* ToString(PlaceRanking r);  // "area", "scan_context"
PlaceRanking PlaceRankingFromString(const std::string& s, const std::string& key);

struct PlaceDbOptions {
  std::string ranking = "scan_context";   // scan_context | area (README: why Scan Context)
  int max_candidates = 3;                 // candidates verified per query at most; >= 1 (results file: why 3)
  int max_keypoints = 500;                // SURF features per scene (strongest; paper ~400); >= 4
  int point_window_px = 1;                // a keypoint takes the nearest return within this radius, px
  Eigen::Vector3d up = {0.0, -1.0, 0.0};  // sensor-frame up axis (camera convention: -y)
  int context_rings = 20;                 // Scan Context rings; >= 1
  int context_sectors = 60;               // Scan Context sectors over 360 deg; >= 4
  double context_max_radius_m = 12.0;     // Scan Context radius, m; > 0
  // Scenes preselected by ring key (each scene's nearest of its contexts); the augmented contexts give
  // every scene 9 ring keys, so among thousands of scenes 25 lost the true one (results file). >= 1
  int context_preselect = 100;
  // Virtual scanner offsets of the augmented Scan Contexts: a grid of this step, -k..k steps along
  // both horizontal axes ((2k + 1)^2 - 1 extra contexts per scene). Step 0 = none. Default chosen
  // on the seed-1 rooms (benchmarks/accuracy/results/2026-12-18-places.md).
  double context_augment_step_m = 0.5;  // m; >= 0
  int context_augment_steps = 1;        // k; >= 1
  // Early stop: after the first candidate, verification stops at a ranking distance above this
  // quantile of the distances between the database's own scenes (taken as different places; see
  // PlaceDatabase::StopDistance). 0 = off (verify up to max_candidates). [0, 1)
  double stop_quantile = 0.0;
  MatchOptions match = PlaceMatch();     // descriptor matching (Lowe ratio, mutual)
  RansacOptions ransac = PaperRansac();  // the paper's quadruple RANSAC + GOODSAC
  LoopScoreOptions score;                // S (Theta 3 deg, N = 3, accept 0.5)
  void Check() const;                    // ConfigError naming "places.<field>"
  static RansacOptions PaperRansac();    // paper method, no tight refits, residual scale none
  // Lowe ratio 0.9 (matching.h: 0.8): bearing-angle images of a scanner moved by the paper's 0.8 m
  // keep too few 0.8-ratio matches for S's 17 valid pairs (results file: chosen on the seed-1 rooms).
  static MatchOptions PlaceMatch();
};

struct PlaceScene {
  std::string session;
  int frame = 0;
  std::vector<Eigen::Vector2f> pixels;  // keypoint pixels in the bearing-angle image
  std::vector<int8_t> laplacian;        // SURF Laplacian signs
  cv::Mat descriptors;                  // CV_32F, one row per keypoint
  std::vector<Eigen::Vector3d> points;  // sensor-frame point of each keypoint, m
  double max_range_m = 0.0;             // largest range of the scan, m (D_max of S)
  double alpha_rad = 0.0;               // angular resolution measured on the scan
  double area_m2 = 0.0;                 // Area (eq. 6)
  Eigen::MatrixXf context;              // rings x sectors, m
  Eigen::VectorXf ring_key;             // rings
  // The augmented contexts and their ring keys (seen from the virtual offsets), empty when off.
  std::vector<Eigen::MatrixXf> augmented_contexts;
  std::vector<Eigen::VectorXf> augmented_ring_keys;
};

// Area of eqs. 4-6 (see the header). points CV_32FC3 (sensor frame, m), valid CV_8UC1.
double ScanAngularResolution(const cv::Mat& points, const cv::Mat& valid);
double ScanLineArea(const cv::Mat& points, const cv::Mat& valid, double alpha_rad);
// Scan Context and its ring key of the returns, seen from a virtual scanner at offset (m, in the
// horizontal basis of the context: the sensor's forward axis projected, then up x forward).
void ScanContext(const cv::Mat& points, const cv::Mat& valid, const PlaceDbOptions& o, Eigen::MatrixXf* context,
                 Eigen::VectorXf* ring_key, const Eigen::Vector2d& offset = Eigen::Vector2d::Zero());
// The virtual scanner offsets of the augmented contexts, in PlaceScene::augmented_contexts' order
// (row-major over the grid -k..k x -k..k without the centre), m; empty when augmentation is off.
std::vector<Eigen::Vector2d> ContextAugmentOffsets(const PlaceDbOptions& o);
// Yaw-invariant distance of two Scan Contexts, in [0, 2]; 2 when no sector column overlaps.
double ScanContextDistance(const Eigen::MatrixXf& a, const Eigen::MatrixXf& b);

// A scene from a laser frame: points CV_32FC3, valid CV_8UC1 (non-zero = return), ba_u8 the 8-bit
// bearing-angle image (CV_8UC1), all of one size.
PlaceScene MakePlaceScene(const cv::Mat& points, const cv::Mat& valid, const cv::Mat& ba_u8, const PlaceDbOptions& o,
                          const std::string& session, int frame);

struct PlaceCandidate {
  int scene = 0;          // index into the database
  double distance = 0.0;  // |Area difference| (m^2) or Scan Context distance
};

struct PlaceVerification {
  int scene = 0;
  double distance = 0.0;
  int matches = 0;         // descriptor matches
  int ransac_inliers = 0;  // RANSAC kept set
  bool ransac_ok = false;
  Rigid3d candidate_from_query;
  LoopScoreResult score;  // S over all matches
  bool accepted = false;
  std::string reason;             // "accepted", "too_few_matches", "no_ransac_transform", "score_below_threshold"
  std::vector<Match> match_list;  // query keypoint (s) -> candidate keypoint (t)
  std::vector<int> inliers;       // indices into match_list
};

struct PlaceQueryResult {
  int best = -1;                            // accepted scene index, -1 when none
  std::vector<PlaceCandidate> ranked;       // the ranking (up to max_candidates)
  std::vector<PlaceVerification> verified;  // in order, the last one the accepted one if any
  double seconds = 0.0;                     // ranking + verification, wall clock
  double cpu_seconds = 0.0;                 // the same, CPU time of the calling thread
};

PlaceVerification VerifyPlace(const PlaceScene& query, const PlaceScene& candidate, const PlaceDbOptions& o,
                              uint64_t seed);

class PlaceDatabase {
 public:
  explicit PlaceDatabase(const PlaceDbOptions& o = {});
  int Add(PlaceScene scene);  // returns its index
  const std::vector<PlaceScene>& scenes() const { return scenes_; }
  const PlaceDbOptions& options() const { return options_; }
  // The first k candidates for the query (itself excluded) by the given global feature.
  std::vector<PlaceCandidate> Rank(const PlaceScene& query, PlaceRanking by, int k) const;
  // Rank by options().ranking, verify in order, stop at the first accepted (or, with
  // stop_quantile > 0, at the first candidate after the first beyond StopDistance()).
  PlaceQueryResult Query(const PlaceScene& query, uint64_t seed) const;
  // The early-stop distance of options().ranking: the stop_quantile quantile of the ranking
  // distances between pairs of database scenes, i.e. how close two different places of this
  // database come (a database holding repeated places, e.g. a session's consecutive scans, has
  // same-place pairs among them and a stop distance too low). All pairs of at most 200 scenes
  // (evenly spaced indices); computed once per database, thread safe. +inf when off or < 2 scenes.
  double StopDistance() const;
  // Binary file (atomic write); Load throws InputError naming the file.
  void Save(const std::string& path) const;
  static PlaceDatabase Load(const std::string& path, const PlaceDbOptions& o);

 private:
  PlaceDbOptions options_;
  std::vector<PlaceScene> scenes_;
  std::vector<std::pair<double, int>> by_area_;  // (area, scene) sorted
  struct StopCache;
  mutable std::shared_ptr<StopCache> stop_;  // StopDistance, computed on first use; reset by Add
};

// Loop candidates of a laser session (refine_bundle's laser path): every frame a query against the
// session's other frames; returns accepted pairs (query frame, matched frame, candidate_from_query).
struct PlaceLoop {
  int query = 0, match = 0;
  double score_s = 0.0;
  Rigid3d match_from_query;
};
std::vector<PlaceLoop> PlaceLoopCandidates(const std::vector<PlaceScene>& scenes, const PlaceDbOptions& o,
                                           int min_separation, uint64_t seed);

template <class V> void Visit(V& v, PlaceDbOptions& o) {
  v("ranking", o.ranking, "", "global feature ranking the database: area (eq. 6) or scan_context",
    OneOf({"area", "scan_context"}));
  v("max_candidates", o.max_candidates, "", "candidates verified per query at most", Min(1));
  v("max_keypoints", o.max_keypoints, "", "SURF features per scene", Min(4));
  v("point_window_px", o.point_window_px, "px", "a keypoint takes the nearest return within this radius", Min(0));
  v("context_rings", o.context_rings, "", "Scan Context rings", Min(1));
  v("context_sectors", o.context_sectors, "", "Scan Context sectors", Min(4));
  v("context_max_radius_m", o.context_max_radius_m, "m", "Scan Context radius", Positive());
  v("context_preselect", o.context_preselect, "", "candidates preselected by ring key", Min(1));
  v("context_augment_step_m", o.context_augment_step_m, "m",
    "grid step of the virtual scanner offsets of a scene's extra Scan Contexts (0 = none)", Min(0));
  v("context_augment_steps", o.context_augment_steps, "", "grid steps each side of the scene's spot", Min(1));
  v("stop_quantile", o.stop_quantile, "",
    "stop verifying beyond this quantile of the database's scene-to-scene ranking distances (0 = off)", Range(0, 1));
}

}  // namespace recon
