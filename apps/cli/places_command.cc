#include "apps/cli/places_command.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <set>

#include "pipeline/config/job.h"
#include "pipeline/core/error.h"
#include "pipeline/core/seed.h"
#include "pipeline/correspondence/draw_matches.h"
#include "pipeline/driver/job_runner.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/retrieval/place_db.h"
#include "stages/extract_frames/laser_place_scene.h"

namespace recon {
namespace {

constexpr const char* kDbFile = "places.db";

// The named laser sessions (all laser sessions when none is named); naming an RGB-D or unknown
// session is an error.
std::vector<const SessionSpec*> LaserSessions(const JobSpec& job, const std::vector<std::string>& names) {
  std::vector<const SessionSpec*> out;
  if (names.empty()) {
    for (const SessionSpec& s : job.sessions)
      if (IsLaserSource(s.source)) out.push_back(&s);
    if (out.empty()) throw ConfigError("the job has no laser session", "sessions");
    return out;
  }
  for (const std::string& n : names) {
    const SessionSpec* s = job.FindSession(n);
    if (s == nullptr) throw ConfigError("no session named '" + n + "' in the job", "--session");
    if (!IsLaserSource(s->source)) throw ConfigError("session '" + n + "' is not a laser session", "--session");
    out.push_back(s);
  }
  return out;
}

// extract_frames where missing or stale (a no-op when up to date).
void EnsureFrames(const JobSpec& job, const std::vector<const SessionSpec*>& sessions) {
  RunOptions ro;
  for (const SessionSpec* s : sessions) ro.sessions.push_back(s->name);
  ro.quiet = true;
  if (RunStages(job, ro, StageId::kExtractFrames, StageId::kExtractFrames) != 0)
    throw InputError(job.SessionDir(*sessions[0]), "extract_frames failed (run `recon run JOB --only extract_frames`)");
}

struct SessionFrames {
  std::string dir;
  FrameIndex index;
};

SessionFrames OpenFrames(const JobSpec& job, const SessionSpec& s) {
  SessionFrames f;
  f.dir = JoinPath(job.SessionDir(s), "10_frames");
  f.index = ReadFrameIndex(JoinPath(f.dir, kFrameIndexName));
  return f;
}

PlaceDbOptions OptionsOf(const PlacesArgs& a) {
  PlaceDbOptions o;
  o.ranking = a.ranking;
  o.max_candidates = a.max_candidates;
  o.stop_quantile = a.stop_quantile;
  o.Check();
  return o;
}

int Build(const PlacesArgs& a) {
  const JobSpec job = LoadCheckedJob(a.job_file, a.sets);
  const std::vector<const SessionSpec*> sessions = LaserSessions(job, a.sessions);
  EnsureFrames(job, sessions);
  const PlaceDbOptions o = OptionsOf(a);
  const std::string path = JoinPath(a.db_dir, kDbFile);
  std::set<std::string> replaced;
  for (const SessionSpec* s : sessions) replaced.insert(s->name);
  PlaceDatabase db(o);
  if (FileExists(path))
    for (const PlaceScene& s : PlaceDatabase::Load(path, o).scenes())
      if (!replaced.count(s.session)) db.Add(s);
  for (const SessionSpec* s : sessions) {
    const SessionFrames f = OpenFrames(job, *s);
    for (const FrameEntry* e : f.index.OkFrames()) db.Add(LaserPlaceScene(f.dir, f.index, *e, o, s->name));
  }
  MakeDirs(a.db_dir);
  db.Save(path);
  std::string tsv = "session\tframe\tarea_m2\talpha_deg\tkeypoints\tmax_range_m\n";
  for (const PlaceScene& s : db.scenes())
    tsv += fmt::format("{}\t{}\t{:.4f}\t{:.4f}\t{}\t{:.3f}\n", s.session, s.frame, s.area_m2, s.alpha_rad * 180 / M_PI,
                       s.points.size(), s.max_range_m);
  WriteFileAtomic(JoinPath(a.db_dir, "scenes.tsv"), tsv);
  std::printf("places: %zu scenes in %s\n", db.scenes().size(), path.c_str());
  return 0;
}

// Reference positions of every frame of the database's and the queries' sessions.
using PoseTable = std::map<std::pair<std::string, int>, Eigen::Vector3d>;

void AddPoses(const std::string& session, const FrameIndex& index, PoseTable* t) {
  for (const FrameEntry& e : index.frames)
    if (e.has_pose) (*t)[{session, int(e.id)}] = e.world_from_cam.translation;
}

int Query(const PlacesArgs& a) {
  const JobSpec job = LoadCheckedJob(a.job_file, a.sets);
  const std::vector<const SessionSpec*> sessions = LaserSessions(job, a.sessions);
  EnsureFrames(job, sessions);
  const PlaceDbOptions o = OptionsOf(a);
  const PlaceDatabase db = PlaceDatabase::Load(JoinPath(a.db_dir, kDbFile), o);
  std::set<std::pair<std::string, std::string>> same_world;
  for (const std::string& p : a.same_world) {
    const size_t eq = p.find('=');
    if (eq == std::string::npos) throw ConfigError("expected SESSION_A=SESSION_B, got '" + p + "'", "--same-world");
    same_world.insert({p.substr(0, eq), p.substr(eq + 1)});
    same_world.insert({p.substr(eq + 1), p.substr(0, eq)});
  }
  auto shares = [&](const std::string& x, const std::string& y) { return x == y || same_world.count({x, y}) > 0; };
  // Reference poses of the database's sessions (those in the job).
  PoseTable poses;
  std::set<std::string> db_sessions;
  for (const PlaceScene& s : db.scenes()) db_sessions.insert(s.session);
  for (const std::string& n : db_sessions)
    if (const SessionSpec* s = job.FindSession(n);
        s && FileExists(JoinPath(JoinPath(job.SessionDir(*s), "10_frames"), kFrameIndexName)))
      AddPoses(n, OpenFrames(job, *s).index, &poses);
  MakeDirs(a.out_dir);
  if (a.pictures) MakeDirs(JoinPath(a.out_dir, "pictures"));
  std::string queries =
      "query_session\tquery_frame\tbest_session\tbest_frame\tscore_s\tvalid_pairs\taccepted\tscenes_matched\tseconds\n";
  std::string cands =
      "query_session\tquery_frame\trank\tscene_session\tscene_frame\tdistance\tverified\tmatches\transac_inliers\t"
      "score_s\tvalid_pairs\treason\ttx\tty\ttz\tqw\tqx\tqy\tqz\n";
  int n_queries = 0, n_accepted = 0, n_correct = 0, n_false = 0, n_with_truth = 0, matched_total = 0;
  double seconds_total = 0, cpu_total = 0, scene_seconds_total = 0;
  uint64_t qseed = 0x9ace5ull;
  for (const SessionSpec* s : sessions) {
    const SessionFrames f = OpenFrames(job, *s);
    AddPoses(s->name, f.index, &poses);
    for (const FrameEntry* e : f.index.OkFrames()) {
      const auto t0 = std::chrono::steady_clock::now();
      const PlaceScene q = LaserPlaceScene(f.dir, f.index, *e, o, s->name);
      scene_seconds_total += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const PlaceQueryResult r = db.Query(q, MixSeed64(qseed++));
      ++n_queries;
      seconds_total += r.seconds;
      cpu_total += r.cpu_seconds;
      matched_total += int(r.verified.size());
      // The reported candidate: the accepted one, else the verified one with the highest S.
      int shown = -1;
      for (int i = 0; i < int(r.verified.size()); ++i)
        if (shown < 0 || r.verified[size_t(i)].score.score > r.verified[size_t(shown)].score.score) shown = i;
      if (r.best >= 0) shown = int(r.verified.size()) - 1;
      const PlaceVerification* v = shown >= 0 ? &r.verified[size_t(shown)] : nullptr;
      const PlaceScene* best = v ? &db.scenes()[size_t(v->scene)] : nullptr;
      queries += fmt::format("{}\t{}\t{}\t{}\t{:.4f}\t{}\t{}\t{}\t{:.6f}\n", s->name, e->id, best ? best->session : "-",
                             best ? best->frame : -1, v ? v->score.score : 0.0, v ? v->score.num_valid : 0,
                             r.best >= 0 ? 1 : 0, r.verified.size(), r.seconds);
      for (size_t k = 0; k < r.ranked.size(); ++k) {
        const PlaceScene& c = db.scenes()[size_t(r.ranked[k].scene)];
        const PlaceVerification* cv = k < r.verified.size() ? &r.verified[k] : nullptr;
        const Rigid3d t = cv ? cv->candidate_from_query : Rigid3d();
        cands += fmt::format(
            "{}\t{}\t{}\t{}\t{}\t{:.6g}\t{}\t{}\t{}\t{:.4f}\t{}\t{}\t{:.5f}\t{:.5f}\t{:.5f}\t{:.6f}\t{:.6f}\t{:.6f}\t{:"
            ".6f}\n",
            s->name, e->id, k + 1, c.session, c.frame, r.ranked[k].distance, cv ? 1 : 0, cv ? cv->matches : 0,
            cv ? cv->ransac_inliers : 0, cv ? cv->score.score : 0.0, cv ? cv->score.num_valid : 0,
            cv ? cv->reason : "not_verified", t.translation.x(), t.translation.y(), t.translation.z(), t.rotation.w(),
            t.rotation.x(), t.rotation.y(), t.rotation.z());
      }
      // Ground truth: is there a same-world database scene within the radius, and is the accepted one such?
      const auto qp = poses.find({s->name, int(e->id)});
      auto is_place = [&](const PlaceScene& c) {
        if (qp == poses.end() || !shares(s->name, c.session)) return false;
        const auto cp = poses.find({c.session, c.frame});
        return cp != poses.end() && (cp->second - qp->second).norm() <= a.truth_radius_m;
      };
      bool has_truth = false;
      for (const PlaceScene& c : db.scenes())
        if (!(c.session == q.session && c.frame == q.frame) && is_place(c)) has_truth = true;
      n_with_truth += has_truth ? 1 : 0;
      if (r.best >= 0) {
        ++n_accepted;
        (is_place(db.scenes()[size_t(r.best)]) ? n_correct : n_false)++;
      }
      if (a.pictures && v && !v->match_list.empty()) {
        const PlaceScene& c = db.scenes()[size_t(v->scene)];
        const SessionSpec* cs = job.FindSession(c.session);
        if (cs) {
          const SessionFrames cf = OpenFrames(job, *cs);
          const FrameEntry* ce = nullptr;
          for (const FrameEntry& x : cf.index.frames)
            if (int(x.id) == c.frame) ce = &x;
          if (ce) {
            std::vector<RejectReason> reasons(v->match_list.size(), RejectReason::kRansac);
            for (int i : v->inliers) reasons[size_t(i)] = RejectReason::kKept;
            const cv::Mat pic =
                DrawMatchPicture(ReadLaserFrameImage(JoinPath(f.dir, e->color_file), cv::IMREAD_COLOR),
                                 ReadLaserFrameImage(JoinPath(cf.dir, ce->color_file), cv::IMREAD_COLOR), q.pixels,
                                 c.pixels, v->match_list, reasons);
            std::vector<uchar> png;
            cv::imencode(".png", pic, png);
            WriteFileAtomic(
                JoinPath(a.out_dir, fmt::format("pictures/{}_{:06}__{}_{:06}.png", s->name, e->id, c.session, c.frame)),
                png.data(), png.size());
          }
        }
      }
    }
  }
  WriteFileAtomic(JoinPath(a.out_dir, "queries.tsv"), queries);
  WriteFileAtomic(JoinPath(a.out_dir, "candidates.tsv"), cands);
  const double nq = std::max(1, n_queries);
  const std::string summary = fmt::format(
      "# recon places query: {} queries against {} scenes (ranking {}, at most {} verified)\n"
      "queries: {}\nscenes: {}\nranking: {}\naccepted: {}\n"
      "queries_with_truth: {}  # a same-world database scene within truth_radius_m exists\n"
      "recognised: {}\nrecognition_rate: {:.4f}  # recognised / queries_with_truth\n"
      "false_acceptances: {}  # accepted scene not within truth_radius_m in the same world\n"
      "truth_radius_m: {}\nscenes_matched_per_query: {:.3f}\nseconds_per_query: {:.6f}  # ranking + verification\n"
      "cpu_seconds_per_query: {:.6f}  # the same, CPU time\n"
      "scene_seconds_per_query: {:.6f}  # reading the frame, SURF, global features\n",
      n_queries, db.scenes().size(), o.ranking, o.max_candidates, n_queries, db.scenes().size(), o.ranking, n_accepted,
      n_with_truth, n_correct, n_with_truth ? double(n_correct) / n_with_truth : 0.0, n_false, a.truth_radius_m,
      matched_total / nq, seconds_total / nq, cpu_total / nq, scene_seconds_total / nq);
  WriteFileAtomic(JoinPath(a.out_dir, "summary.yaml"), summary);
  std::fputs(summary.c_str(), stdout);
  return 0;
}

void AddShared(CLI::App* c, PlacesArgs* a) {
  c->add_option("job", a->job_file, "job file (YAML)")->required();
  c->add_option("--db", a->db_dir, "place database folder")->required();
  c->add_option("--session", a->sessions, "only these laser sessions (repeatable; default all laser sessions)");
  c->add_option("--set", a->sets, "override a job key (as for run)");
  c->add_option("--ranking", a->ranking,
                "global feature ranking the database: scan_context (default) or area (the paper's)");
  c->add_option("--max-candidates", a->max_candidates, "candidates verified per query at most (default 3)");
  c->add_option("--stop-quantile", a->stop_quantile,
                "after the first candidate, stop verifying beyond this quantile of the database's scene-to-scene "
                "ranking distances (default 0 = off)");
}

}  // namespace

CLI::App* AddPlacesCommand(CLI::App* app, PlacesArgs* a) {
  CLI::App* places = app->add_subcommand("places", "laser place recognition: build a scene database, query it");
  places->require_subcommand(1);
  a->build = places->add_subcommand("build", "add every frame of the laser sessions to the place database");
  AddShared(a->build, a);
  a->query = places->add_subcommand("query", "query every frame of the laser sessions against the database");
  AddShared(a->query, a);
  a->query->add_option("--out", a->out_dir, "output folder (queries.tsv, candidates.tsv, summary.yaml)")->required();
  a->query->add_option("--same-world", a->same_world, "sessions sharing a world frame, A=B (repeatable; ground truth)");
  a->query->add_option("--truth-radius-m", a->truth_radius_m, "same place within this distance, m (default 1)");
  a->query->add_flag("--pictures", a->pictures, "write the matches of each query's shown candidate as pictures");
  return places;
}

int RunPlacesCommand(const PlacesArgs& a) { return a.build->parsed() ? Build(a) : Query(a); }

}  // namespace recon
