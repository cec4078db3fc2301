// Laser place database (seed 004): Area of a hand-made box room, the ranking and the verification
// on synthetic rooms scanned by the tilting 2-D laser, S = 0 when every point leaves its cone, no
// acceptance between different rooms, and the database file round trip.
#include "pipeline/retrieval/place_db.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "pipeline/sources/range_image.h"
#include "pipeline/sources/synthetic_laser.h"
#include "pipeline/sources/synthetic_rooms.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

// Hit of a ray from c along direction angle th (horizontal plane) with the walls of the
// rectangle [x0, x1] x [y0, y1] around c.
double BoxRange(double cx, double cy, double th, double x0, double x1, double y0, double y1) {
  const double dx = std::cos(th), dy = std::sin(th);
  double t = 1e9;
  if (dx > 1e-12) t = std::min(t, (x1 - cx) / dx);
  if (dx < -1e-12) t = std::min(t, (x0 - cx) / dx);
  if (dy > 1e-12) t = std::min(t, (y1 - cy) / dy);
  if (dy < -1e-12) t = std::min(t, (y0 - cy) / dy);
  return t;
}

TEST(PlaceDb, AreaOfHandMadeBoxRoom) {
  // A 4 m x 6 m room, the sensor off centre at (1.5, 2); three scan lines of 1440 beams over 360
  // degrees (alpha 0.25 deg): the full fan, the front half only (y > 2: half the area is missing),
  // and a line with every other beam missing (no neighbouring pair: no area).
  // Consecutive returns on the walls span triangles of area 1/2 r_j r_j+1 sin(alpha): their sum is
  // the polygon through the hits, the room minus slivers at the four corners (< 0.1 %).
  const int n = 1440;
  cv::Mat pts(3, n, CV_32FC3, cv::Scalar(0, 0, 0)), valid(3, n, CV_8UC1, cv::Scalar(0));
  for (int j = 0; j < n; ++j) {
    const double th = 2 * M_PI * j / n, r = BoxRange(1.5, 2.0, th, 0, 4, 0, 6);
    const cv::Vec3f p(float(r * std::cos(th)), float(r * std::sin(th)), 0.f);
    for (int row = 0; row < 3; ++row) pts.at<cv::Vec3f>(row, j) = p;
    valid.at<uint8_t>(0, j) = 1;
    valid.at<uint8_t>(1, j) = th > 0 && th < M_PI ? 1 : 0;
    valid.at<uint8_t>(2, j) = j % 2;
  }
  const double alpha = ScanAngularResolution(pts, valid);
  EXPECT_NEAR(alpha * 180 / M_PI, 0.25, 1e-4);
  const double area = ScanLineArea(pts, valid, alpha);
  EXPECT_NEAR(area, 24.0, 0.024);
  EXPECT_LT(area, 24.0);
  // Only the front half: the rectangle [0, 4] x [2, 6] = 16 m^2 (minus the two corner slivers).
  valid.row(0).setTo(0);
  EXPECT_NEAR(ScanLineArea(pts, valid, alpha), 16.0, 0.02);
  valid.row(1).setTo(0);
  EXPECT_EQ(ScanLineArea(pts, valid, alpha), 0.0);
}

struct Scan {
  cv::Mat points, valid, ba;
};

Scan Render(const SyntheticScene& room, const Rigid3d& pose, uint64_t seed,
            const SyntheticLaserObstacles& obstacles = {}) {
  SyntheticLaserOptions lo;
  lo.seed = seed;
  const LaserScan scan = RenderSyntheticLaserScan(room, pose, lo, 0, 0.0, obstacles);
  LaserImageOptions io;
  io.layout = "organised";
  io.line_length = lo.cols();
  const RangeImage ri = BuildRangeImage(scan, io);
  return {ri.points, ri.valid, BearingAngleToU8(BearingAngleImage(ri.points, ri.valid))};
}

PlaceScene SceneOf(const Scan& s, const std::string& session, int frame, const PlaceDbOptions& o = {}) {
  return MakePlaceScene(s.points, s.valid, s.ba, o, session, frame);
}

class PlaceRooms : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    for (const SyntheticSceneOptions& o : MakeSyntheticRooms(6, 7)) rooms_.emplace_back(o);
    for (size_t i = 0; i < rooms_.size(); ++i)
      db_scenes_.push_back(SceneOf(Render(rooms_[i], RoomSpot(rooms_[i]), 11 + i), "db", int(i)));
  }
  static void TearDownTestSuite() {
    rooms_.clear();
    db_scenes_.clear();
  }
  static std::vector<SyntheticScene> rooms_;
  static std::vector<PlaceScene> db_scenes_;
};
std::vector<SyntheticScene> PlaceRooms::rooms_;
std::vector<PlaceScene> PlaceRooms::db_scenes_;

TEST_F(PlaceRooms, RankingPutsTheTrueRoomFirstAndVerificationAcceptsIt) {
  PlaceDatabase db;
  for (const PlaceScene& s : db_scenes_) db.Add(s);
  for (size_t i = 0; i < rooms_.size(); ++i) {
    // Same spot, new noise, two persons standing 3 m away.
    const Rigid3d pose = RoomSpot(rooms_[i]);
    const std::vector<SyntheticBox> people = StandingPeople(rooms_[i], pose, 2, 3.0, 5 + i);
    const PlaceScene q = SceneOf(Render(rooms_[i], pose, 99 + i, [&](int) { return people; }), "q", int(i));
    EXPECT_GT(q.points.size(), 100u);
    // Without people the true room ranks first by either global feature; the people take area
    // away (their shadows), so with them it is among the first three.
    const PlaceScene empty = SceneOf(Render(rooms_[i], pose, 199 + i), "q", int(i));
    for (PlaceRanking by : {PlaceRanking::kArea, PlaceRanking::kScanContext}) {
      const std::vector<PlaceCandidate> ranked = db.Rank(empty, by, 3);
      ASSERT_EQ(ranked.size(), 3u);
      EXPECT_EQ(ranked[0].scene, int(i)) << "room " << i << " by " << ToString(by);
      EXPECT_LE(ranked[0].distance, ranked[1].distance);
      std::vector<int> top3;
      for (const PlaceCandidate& c : db.Rank(q, by, 3)) top3.push_back(c.scene);
      EXPECT_NE(std::find(top3.begin(), top3.end(), int(i)), top3.end()) << "room " << i << " by " << ToString(by);
    }
    EXPECT_LT(std::abs(empty.area_m2 - db_scenes_[i].area_m2), 0.02 * db_scenes_[i].area_m2);
    const PlaceQueryResult r = db.Query(q, 1);
    EXPECT_EQ(r.best, int(i));
    ASSERT_FALSE(r.verified.empty());
    EXPECT_EQ(r.verified.back().reason, "accepted");
    EXPECT_GE(r.verified.back().score.score, 0.5);
    // The transform is the identity (same spot) within a few cm / a fraction of a degree.
    EXPECT_LT(r.verified.back().candidate_from_query.translation.norm(), 0.05);
    EXPECT_LT(r.verified.back().candidate_from_query.AngleRad() * 180 / M_PI, 0.5);
  }
}

TEST_F(PlaceRooms, ScansMovedByTheToleranceRankTheirRoomFirst) {
  // The paper's tolerance, 0.8 m from the database spot (two directions per room): with the
  // default augmented contexts the Scan Context ranking puts the true room first.
  PlaceDatabase db;
  for (const PlaceScene& s : db_scenes_) db.Add(s);
  for (size_t i = 0; i < rooms_.size(); ++i)
    for (const double dir_deg : {35.0 + 60.0 * double(i), 215.0 + 60.0 * double(i)}) {
      const double d = dir_deg * M_PI / 180;
      const Rigid3d pose = RoomSpot(rooms_[i], 0.8 * std::cos(d), 0.8 * std::sin(d));
      const PlaceScene q = SceneOf(Render(rooms_[i], pose, 51 + i), "q", int(i));
      const std::vector<PlaceCandidate> ranked = db.Rank(q, PlaceRanking::kScanContext, 1);
      ASSERT_EQ(ranked.size(), 1u);
      EXPECT_EQ(ranked[0].scene, int(i)) << "room " << i << ", direction " << dir_deg << " deg";
    }
}

TEST_F(PlaceRooms, NoAcceptanceBetweenDifferentRooms) {
  // Every room against every other room: matched, RANSAC run, scored; none reaches S >= 0.5.
  for (size_t i = 0; i < db_scenes_.size(); ++i)
    for (size_t j = 0; j < db_scenes_.size(); ++j) {
      if (i == j) continue;
      const PlaceVerification v = VerifyPlace(db_scenes_[i], db_scenes_[j], PlaceDbOptions{}, 3 * i + j);
      EXPECT_FALSE(v.accepted) << i << " vs " << j << " S " << v.score.score;
      EXPECT_LT(v.score.score, 0.5);
    }
}

TEST_F(PlaceRooms, QueryNeverMatchesItselfAndScoreIsZeroOutsideTheCone) {
  PlaceDatabase db;
  for (const PlaceScene& s : db_scenes_) db.Add(s);
  for (const PlaceScene& s : db_scenes_) {
    for (PlaceRanking by : {PlaceRanking::kArea, PlaceRanking::kScanContext})
      for (const PlaceCandidate& c : db.Rank(s, by, 10)) EXPECT_NE(c.scene, s.frame);
    EXPECT_EQ(db.Query(s, 2).best, -1);  // its own room is not in the database a second time
  }
  // A 10-degree turn about the up axis moves every feature point out of its 3-degree cone: S = 0.
  const PlaceScene& s = db_scenes_[0];
  const Rigid3d turn(Eigen::Matrix3d(Eigen::AngleAxisd(10 * M_PI / 180, Eigen::Vector3d(0, -1, 0))),
                     Eigen::Vector3d::Zero());
  const LoopScoreResult r = ScoreCandidateTransform(s.points, s.points, turn);
  EXPECT_EQ(r.num_valid, 0);
  EXPECT_EQ(r.score, 0.0);
  EXPECT_GT(ScoreCandidateTransform(s.points, s.points, Rigid3d()).score, 0.5);
}

TEST_F(PlaceRooms, LoopCandidatesOfASession) {
  // A session visiting rooms 0, 1, 2, 3, then room 1 again (new noise, 0.3 m from the first visit):
  // the one loop is (4 -> 1) with about the 0.3 m offset; min_separation 2 keeps neighbours out.
  std::vector<PlaceScene> seq;
  for (int i = 0; i < 4; ++i) seq.push_back(db_scenes_[size_t(i)]);
  seq.push_back(SceneOf(Render(rooms_[1], RoomSpot(rooms_[1], 0.3, 0.0), 77), "db", 4));
  for (int i = 0; i < 5; ++i) seq[size_t(i)].frame = i;
  const std::vector<PlaceLoop> loops = PlaceLoopCandidates(seq, PlaceDbOptions{}, 2, 9);
  ASSERT_EQ(loops.size(), 1u);
  EXPECT_EQ(loops[0].query, 4);
  EXPECT_EQ(loops[0].match, 1);
  EXPECT_GE(loops[0].score_s, 0.5);
  // Query sensor 0.3 m to the right (world x = sensor x) of the matched scan: p_match = p_query + (0.3, 0, 0).
  EXPECT_NEAR(loops[0].match_from_query.translation.x(), 0.3, 0.05);
  EXPECT_LT(loops[0].match_from_query.AngleRad() * 180 / M_PI, 1.0);
}

TEST_F(PlaceRooms, AugmentedContextsSeeTheSceneFromMovedScanners) {
  // The augmented context of offset o is the scene seen by a scanner moved by o: a scan really taken
  // 0.5 m ahead of (world +y, the sensor's forward axis) or 0.5 m left of (world -x) the database
  // spot is nearest to the augmented context of that offset among all of the scene's contexts.
  PlaceDbOptions o;
  o.context_augment_step_m = 0.5;
  o.context_augment_steps = 1;
  const std::vector<Eigen::Vector2d> offsets = ContextAugmentOffsets(o);
  ASSERT_EQ(offsets.size(), 8u);
  for (size_t i = 0; i < 3; ++i) {
    const Scan at_spot = Render(rooms_[i], RoomSpot(rooms_[i]), 21 + i);
    const PlaceScene scene = SceneOf(at_spot, "db", int(i), o);
    ASSERT_EQ(scene.augmented_contexts.size(), offsets.size());
    ASSERT_EQ(scene.augmented_ring_keys.size(), offsets.size());
    const struct {
      double dx, dy;
      Eigen::Vector2d offset;  // forward, left in the sensor's horizontal plane
    } moves[] = {{0.0, 0.5, {0.5, 0.0}}, {-0.5, 0.0, {0.0, 0.5}}, {0.0, -0.5, {-0.5, 0.0}}};
    for (const auto& m : moves) {
      const PlaceScene moved = SceneOf(Render(rooms_[i], RoomSpot(rooms_[i], m.dx, m.dy), 31 + i), "q", 0, o);
      size_t best = offsets.size();  // the centred context
      double best_d = ScanContextDistance(moved.context, scene.context);
      for (size_t k = 0; k < offsets.size(); ++k) {
        const double d = ScanContextDistance(moved.context, scene.augmented_contexts[k]);
        if (d < best_d) best_d = d, best = k;
      }
      ASSERT_LT(best, offsets.size()) << "room " << i << ": the centred context is nearest";
      EXPECT_LT((offsets[best] - m.offset).norm(), 1e-9)
          << "room " << i << " move (" << m.dx << ", " << m.dy << "): nearest offset " << offsets[best].transpose();
    }
    // Seen from the spot itself an augmented context is no closer than the centred one.
    const PlaceScene again = SceneOf(Render(rooms_[i], RoomSpot(rooms_[i]), 41 + i), "q", 0, o);
    for (const Eigen::MatrixXf& a : scene.augmented_contexts)
      EXPECT_GT(ScanContextDistance(again.context, a), ScanContextDistance(again.context, scene.context));
  }
}

TEST_F(PlaceRooms, EarlyStopAtTheDatabasesOwnSceneDistances) {
  // The stop distance is the quantile of the ranking distances between the database's scenes.
  PlaceDbOptions o;
  o.ranking = "scan_context";
  o.stop_quantile = 0.2;
  PlaceDatabase db(o);
  for (size_t i = 0; i + 1 < db_scenes_.size(); ++i) db.Add(db_scenes_[i]);
  auto quantile = [&](size_t n) {
    std::vector<double> d;
    for (size_t a = 0; a < n; ++a)
      for (size_t b = a + 1; b < n; ++b) d.push_back(ScanContextDistance(db_scenes_[a].context, db_scenes_[b].context));
    std::sort(d.begin(), d.end());
    return d[size_t(0.2 * double(d.size()))];
  };
  EXPECT_EQ(db.StopDistance(), quantile(db_scenes_.size() - 1));
  db.Add(db_scenes_.back());  // a new scene: estimated again
  EXPECT_EQ(db.StopDistance(), quantile(db_scenes_.size()));
  PlaceDbOptions off = o;
  off.stop_quantile = 0;
  PlaceDatabase all(off);
  for (const PlaceScene& s : db_scenes_) all.Add(s);
  EXPECT_TRUE(std::isinf(all.StopDistance()));
  for (size_t i = 0; i < rooms_.size(); ++i) {
    // A database scene queried against the others (its room is not there a second time): after the
    // first, only candidates within the stop distance are verified.
    const PlaceQueryResult r = db.Query(db_scenes_[i], 4);
    const PlaceQueryResult r_all = all.Query(db_scenes_[i], 4);
    EXPECT_EQ(r.best, -1);
    ASSERT_FALSE(r.verified.empty());
    for (size_t k = 1; k < r.verified.size(); ++k) EXPECT_LE(r.verified[k].distance, db.StopDistance());
    EXPECT_LE(r.verified.size(), r_all.verified.size());
    // The same spot scanned again is close to its scene: still verified and accepted.
    const PlaceScene q = SceneOf(Render(rooms_[i], RoomSpot(rooms_[i]), 299 + i), "q", int(i));
    EXPECT_EQ(db.Query(q, 5).best, int(i));
  }
}

TEST_F(PlaceRooms, DatabaseFileRoundTrip) {
  testing::TempDir d;
  PlaceDatabase db;
  for (const PlaceScene& s : db_scenes_) db.Add(s);
  db.Save(d / "places.db");
  const PlaceDatabase back = PlaceDatabase::Load(d / "places.db", PlaceDbOptions{});
  ASSERT_EQ(back.scenes().size(), db.scenes().size());
  for (size_t i = 0; i < db.scenes().size(); ++i) {
    const PlaceScene &a = db.scenes()[i], &b = back.scenes()[i];
    EXPECT_EQ(a.session, b.session);
    EXPECT_EQ(a.area_m2, b.area_m2);
    EXPECT_EQ(a.points, b.points);
    EXPECT_EQ(cv::norm(a.descriptors, b.descriptors, cv::NORM_INF), 0.0);
    EXPECT_EQ(a.context, b.context);
    ASSERT_EQ(a.augmented_contexts.size(), 8u);  // the default augmentation
    EXPECT_EQ(a.augmented_contexts, b.augmented_contexts);
    EXPECT_EQ(a.augmented_ring_keys, b.augmented_ring_keys);
    EXPECT_EQ(db.Query(a, 4).best, back.Query(b, 4).best);
  }
  testing::WriteText(d / "bad.db", "not a database");
  EXPECT_THROW(PlaceDatabase::Load(d / "bad.db", PlaceDbOptions{}), InputError);
  EXPECT_THROW(PlaceDatabase::Load(d / "missing.db", PlaceDbOptions{}), InputError);
  PlaceDbOptions bad;
  bad.ranking = "words";
  EXPECT_THROW(bad.Check(), ConfigError);
}

}  // namespace
}  // namespace recon
