// The place-recognition experiments of seed 004 (Zhuang et al., section V) on synthetic rooms
// (the paper's office building is not public): a database of 30 rooms (MakeSyntheticRooms, --seed)
// scanned by the tilting 2-D laser at their database spot, queried by new scans of the same spots
// with people standing or walking, by scans moved and turned from the spot (tolerance), and by 30
// rooms not in the database (false acceptance). Also recall@1/3/5 of the two global features,
// recall@max_candidates of the database's ranking, how often the true room was accepted when it was
// verified, and the time per query against 30, 300 and 3000 scenes. Defaults: PlaceDbOptions'.
//   build/bench/retrieval_places [--sizes 30,300,3000] [--rooms 30] [--ranking area|scan_context]
//                                [--max-candidates 3] [--stop-quantile 0] [--timing-only 1] [--seed 1]
//                                [--groups people,tolerance,unknown,timing] [--augment-step 0.5] [--augment-steps 1]
//                                [--ratio 0.9] [--max-keypoints 500] [--preselect 25] [--why 0]
// Times are the CPU time of the querying thread (ranking + verification; the machine is shared).
// Prints markdown tables (benchmarks/accuracy/results/2026-12-18-places.md).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "pipeline/core/seed.h"
#include "pipeline/retrieval/place_db.h"
#include "pipeline/sources/range_image.h"
#include "pipeline/sources/synthetic_laser.h"
#include "pipeline/sources/synthetic_rooms.h"

using namespace recon;

namespace {

constexpr double kScanSeconds = 3.0;  // a tilting scan of 150 lines (walking people move during it)

PlaceDbOptions g_options;  // the benchmark's database options (scenes are built with them)
bool g_why = false;        // --why 1: print why each rejected true room was rejected

PlaceScene Scan(const SyntheticScene& room, const Rigid3d& pose, uint64_t seed, const SyntheticLaserObstacles& obs,
                const std::string& session, int frame) {
  SyntheticLaserOptions lo;
  lo.seed = seed;
  const LaserScan scan = RenderSyntheticLaserScan(room, pose, lo, 0, 0.0, obs);
  LaserImageOptions io;
  io.layout = "organised";
  io.line_length = lo.cols();
  const RangeImage ri = BuildRangeImage(scan, io);
  return MakePlaceScene(ri.points, ri.valid, BearingAngleToU8(BearingAngleImage(ri.points, ri.valid)), g_options,
                        session, frame);
}

struct Outcome {
  int queries = 0, correct = 0, wrong = 0, matched = 0;
  double seconds = 0;
  int r1[2] = {0, 0}, r3[2] = {0, 0}, r5[2] = {0, 0};  // recall@k by area / scan context
  int ranked = 0;                                      // truth within the database's max_candidates
  int truth_verified = 0, truth_accepted = 0;          // truth verified / accepted when verified
  void Add(const PlaceDatabase& db, const PlaceScene& q, int truth, uint64_t seed) {
    const PlaceQueryResult r = db.Query(q, seed);
    ++queries;
    matched += int(r.verified.size());
    seconds += r.cpu_seconds;
    if (r.best >= 0) (r.best == truth ? correct : wrong)++;
    for (const PlaceCandidate& c : r.ranked) ranked += c.scene == truth;
    for (const PlaceVerification& v : r.verified)
      if (v.scene == truth) {
        ++truth_verified;
        truth_accepted += v.accepted;
        if (!v.accepted && g_why)  // why the true room was rejected (stderr: a diagnosis, not a table)
          std::fprintf(stderr,
                       "truth rejected: query %d, %s, %d matches, %d inliers, %d valid pairs, S %.3f, t %.3f m\n",
                       queries - 1, v.reason.c_str(), v.matches, v.ransac_inliers, v.score.num_valid, v.score.score,
                       v.candidate_from_query.translation.norm());
      }
    for (int m = 0; m < 2; ++m) {
      const std::vector<PlaceCandidate> ranked =
          db.Rank(q, m == 0 ? PlaceRanking::kArea : PlaceRanking::kScanContext, 5);
      for (int k = 0; k < int(ranked.size()); ++k)
        if (ranked[size_t(k)].scene == truth) {
          r1[m] += k < 1;
          r3[m] += k < 3;
          r5[m] += k < 5;
        }
    }
  }
  void Print(const char* name, const char* paper) const {
    const double n = std::max(1, queries);
    std::printf(
        "| %s | %d | %.2f %% | %d | %.2f | %.2f | %.1f / %.1f / %.1f %% | %.1f / %.1f / %.1f %% | %.1f %% | %d / %d | "
        "%s |\n",
        name, queries, 100.0 * correct / n, wrong, matched / n, 1e3 * seconds / n, 100 * r1[0] / n, 100 * r3[0] / n,
        100 * r5[0] / n, 100 * r1[1] / n, 100 * r3[1] / n, 100 * r5[1] / n, 100 * ranked / n, truth_accepted,
        truth_verified, paper);
    std::fflush(stdout);
  }
};

std::vector<int> ParseSizes(const char* s) {
  std::vector<int> v;
  for (const char* p = s; *p;) {
    v.push_back(std::atoi(p));
    while (*p && *p != ',') ++p;
    if (*p == ',') ++p;
  }
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> sizes = {30, 300, 3000};
  int n_rooms = 30;
  PlaceDbOptions options;
  bool timing_only = false;
  uint64_t seed = 1;                                       // database rooms; rooms not in it: seed + 1
  std::string groups = "people,tolerance,unknown,timing";  // which tables to print
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--ranking")) options.ranking = argv[i + 1];
    if (!std::strcmp(argv[i], "--timing-only")) timing_only = std::atoi(argv[i + 1]) != 0;
    if (!std::strcmp(argv[i], "--max-candidates")) options.max_candidates = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--stop-quantile")) options.stop_quantile = std::atof(argv[i + 1]);
    if (!std::strcmp(argv[i], "--sizes")) sizes = ParseSizes(argv[i + 1]);
    if (!std::strcmp(argv[i], "--rooms")) n_rooms = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--augment-step")) options.context_augment_step_m = std::atof(argv[i + 1]);
    if (!std::strcmp(argv[i], "--augment-steps")) options.context_augment_steps = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--ratio")) options.match.ratio = float(std::atof(argv[i + 1]));
    if (!std::strcmp(argv[i], "--max-keypoints")) options.max_keypoints = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--preselect")) options.context_preselect = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--why")) g_why = std::atoi(argv[i + 1]) != 0;
    if (!std::strcmp(argv[i], "--seed")) seed = uint64_t(std::atoll(argv[i + 1]));
    if (!std::strcmp(argv[i], "--groups")) groups = argv[i + 1];
  }
  options.Check();
  g_options = options;
  std::vector<SyntheticScene> rooms, others;
  for (const SyntheticSceneOptions& o : MakeSyntheticRooms(n_rooms, seed)) rooms.emplace_back(o);
  for (const SyntheticSceneOptions& o : MakeSyntheticRooms(n_rooms, seed + 1)) others.emplace_back(o);
  PlaceDatabase db(options);
  for (int i = 0; i < n_rooms; ++i) db.Add(Scan(rooms[size_t(i)], RoomSpot(rooms[size_t(i)]), 100 + i, {}, "db", i));
  std::printf(
      "ranking %s, at most %d verified, stop_quantile %g: stop distance %g; augmentation step %g m, %d steps; "
      "ratio %g, %d keypoints; database seed %llu\n\n",
      options.ranking.c_str(), options.max_candidates, options.stop_quantile, db.StopDistance(),
      options.context_augment_step_m, options.context_augment_steps, double(options.match.ratio), options.max_keypoints,
      (unsigned long long)seed);

  if (timing_only) groups = "timing";
  auto has = [&](const char* g) { return groups.find(g) != std::string::npos; };
  {
    std::printf(
        "| queries | n | recognised | false acc. | scenes matched | CPU ms/query | recall@1/3/5 Area | "
        "recall@1/3/5 Scan Context | recall@max | truth accepted / verified | paper |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|\n");
    auto run = [&](const char* name, const char* paper, auto obstacles_of, double dx_max, double yaw_deg,
                   uint64_t salt) {
      Outcome out;
      for (int i = 0; i < n_rooms; ++i) {
        const SyntheticScene& room = rooms[size_t(i)];
        const uint64_t h = MixSeed64(salt * 1000 + uint64_t(i));
        const double dir = double(h % 3600) / 3600 * 2 * M_PI;
        const Rigid3d pose = RoomSpot(room, dx_max * std::cos(dir), dx_max * std::sin(dir), (h & 1 ? 1 : -1) * yaw_deg);
        out.Add(db, Scan(room, pose, h, obstacles_of(room, pose, h), "q", i), i, h);
      }
      out.Print(name, paper);
      return out;
    };
    auto none = [](const SyntheticScene&, const Rigid3d&, uint64_t) { return SyntheticLaserObstacles{}; };
    if (has("people")) run("same spot, no people", "-", none, 0, 0, 1);
    const double dists[] = {4.0, 3.0, 2.5, 1.5};
    const char* paper_d[] = {"92.24 %", "91.85 %", "93.23 %", "91.89 %"};
    for (int k = 0; k < 4 && has("people"); ++k) {
      char name[64];
      std::snprintf(name, sizeof name, "1 person at %.1f m", dists[k]);
      run(
          name, paper_d[k],
          [&](const SyntheticScene& room, const Rigid3d& pose, uint64_t h) -> SyntheticLaserObstacles {
            const std::vector<SyntheticBox> p = StandingPeople(room, pose, 1, dists[k], h);
            return [p](int) { return p; };
          },
          0, 0, 10 + k);
    }
    for (int n : has("people") ? std::vector<int>{2, 3, 4} : std::vector<int>{}) {
      char name[64];
      std::snprintf(name, sizeof name, "%d persons at 1.5-4 m", n);
      run(
          name,
          n == 3   ? "91.12 %"
          : n == 4 ? "72.87 %"
                   : "-",
          [&](const SyntheticScene& room, const Rigid3d& pose, uint64_t h) -> SyntheticLaserObstacles {
            const std::vector<SyntheticBox> p = StandingPeople(room, pose, n, 1.5 + 2.5 * double(h % 1000) / 1000, h);
            return [p](int) { return p; };
          },
          0, 0, 20 + n);
    }
    for (int n : has("people") ? std::vector<int>{1, 2, 3} : std::vector<int>{}) {
      char name[64];
      std::snprintf(name, sizeof name, "%d walking (1 m/s, 3 s scan)", n);
      run(
          name,
          n == 1   ? "90.81 % (paper's first walking case)"
          : n == 2 ? "78.83 % (paper's second)"
                   : "-",
          [&](const SyntheticScene& room, const Rigid3d& pose, uint64_t h) -> SyntheticLaserObstacles {
            const SyntheticScene* r = &room;
            return [r, pose, h, n](int row) { return WalkingPeople(*r, pose, n, 1.0, kScanSeconds * row / 150.0, h); };
          },
          0, 0, 30 + n);
    }
    std::printf(
        "\nTolerance (no people):\n\n| offset | n | recognised | false acc. | scenes matched | CPU ms/query | "
        "recall@1/3/5 Area | recall@1/3/5 Scan Context | recall@max | truth accepted / verified | paper |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (double t : has("tolerance") ? std::vector<double>{0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2} : std::vector<double>{}) {
      char name[64];
      std::snprintf(name, sizeof name, "translation %.1f m", t);
      run(name, t <= 0.8 ? "safe up to 0.8 m" : "-", none, t, 0, 40 + uint64_t(t * 10));
    }
    for (double a :
         has("tolerance") ? std::vector<double>{5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0} : std::vector<double>{}) {
      char name[64];
      std::snprintf(name, sizeof name, "rotation %.0f deg", a);
      run(name, a <= 20 ? "safe up to 20 deg" : "-", none, 0, a, 60 + uint64_t(a));
    }
    // Rooms not in the database: every acceptance is false.
    if (has("unknown")) {
      Outcome out;
      for (int i = 0; i < n_rooms; ++i)
        out.Add(db, Scan(others[size_t(i)], RoomSpot(others[size_t(i)]), 7000 + i, {}, "other", i), -1, 7000 + i);
      std::printf(
          "\nRooms not in the database: %d queries, %d accepted (false acceptances), %.2f scenes matched per "
          "query, %.2f CPU ms per query\n",
          out.queries, out.wrong, double(out.matched) / out.queries, 1e3 * out.seconds / out.queries);
    }
  }
  // Time per query against growing databases: more rooms (seeds 3, 4, ...), one spot each.
  if (has("timing")) {
    std::printf(
        "\n| scenes | ranking | CPU ms/query (mean) | CPU ms/query (max) | scenes matched | recognised | recall@max |\n"
        "|---|---|---|---|---|---|---|\n");
    std::vector<PlaceScene> queries;
    for (int i = 0; i < n_rooms; ++i) {
      const uint64_t h = MixSeed64(999 + uint64_t(i));
      const std::vector<SyntheticBox> p = StandingPeople(rooms[size_t(i)], RoomSpot(rooms[size_t(i)]), 2, 3.0, h);
      queries.push_back(Scan(
          rooms[size_t(i)], RoomSpot(rooms[size_t(i)]), h, [p](int) { return p; }, "q", i));
    }
    uint64_t extra_seed = seed + 2;  // the database's and the unknown rooms' seeds excluded
    for (int size : sizes) {
      while (int(db.scenes().size()) < size) {
        const std::vector<SyntheticSceneOptions> more = MakeSyntheticRooms(n_rooms, extra_seed++);
        for (const SyntheticSceneOptions& o : more) {
          if (int(db.scenes().size()) >= size) break;
          const SyntheticScene room(o);
          db.Add(
              Scan(room, RoomSpot(room), extra_seed * 1000 + db.scenes().size(), {}, "extra", int(db.scenes().size())));
        }
      }
      for (const char* ranking : {"area", "scan_context"}) {
        PlaceDbOptions ro = options;
        ro.ranking = ranking;
        PlaceDatabase view(ro);
        for (const PlaceScene& sc : db.scenes()) view.Add(sc);
        double total = 0, worst = 0;
        int matched = 0, ok = 0, in_ranking = 0;
        for (int i = 0; i < n_rooms; ++i) {
          const PlaceQueryResult r = view.Query(queries[size_t(i)], 5);
          for (const PlaceCandidate& c : r.ranked) in_ranking += c.scene == i;
          total += r.cpu_seconds;
          worst = std::max(worst, r.cpu_seconds);
          matched += int(r.verified.size());
          ok += r.best == i;
        }
        std::printf("| %zu | %s | %.2f | %.2f | %.2f | %d / %d | %d / %d |\n", db.scenes().size(), ranking,
                    1e3 * total / n_rooms, 1e3 * worst, double(matched) / n_rooms, ok, n_rooms, in_ranking, n_rooms);
        std::fflush(stdout);
      }
    }
  }
  return 0;
}
