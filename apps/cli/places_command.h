// `recon places build|query`: the laser place database (pipeline/retrieval/place_db.h) over the
// laser sessions of a job (their 10_frames; extract_frames is run first where it is missing or
// stale). Contract (issue 18):
//   recon places build JOB.yaml --db DIR [--session NAME...]
//       every frame of the named laser sessions (default: all) becomes a scene of DIR/places.db
//       (scenes of those sessions already there are replaced); DIR/scenes.tsv lists them.
//   recon places query JOB.yaml --db DIR --out DIR [--session NAME...]
//       every frame of the named sessions is a query; OUT/queries.tsv (one row per query:
//       query_session query_frame best_session best_frame score_s valid_pairs accepted
//       scenes_matched seconds), OUT/candidates.tsv (the ranking, each verified candidate's
//       matches, inliers, S, transform and accept/reject reason), OUT/summary.yaml.
// Ground truth of the summary: a database scene is the query's place when both frames have a
// reference pose, their sessions share a world frame (the same session, or a pair given by
// --same-world A=B) and their positions are within --truth-radius-m. A query is recognised when
// the accepted scene is such a place; an accepted scene that is not is a false acceptance.
#pragma once

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

namespace recon {

struct PlacesArgs {
  CLI::App* build = nullptr;
  CLI::App* query = nullptr;
  std::string job_file, db_dir, out_dir, ranking = "scan_context";
  std::vector<std::string> sessions, sets, same_world;
  int max_candidates = 3;      // PlaceDbOptions::max_candidates
  double stop_quantile = 0.0;  // PlaceDbOptions::stop_quantile (0 = off)
  double truth_radius_m = 1.0;
  bool pictures = false;
};

// Adds `places` with its two subcommands to app; returns the `places` command.
CLI::App* AddPlacesCommand(CLI::App* app, PlacesArgs* args);
// Runs the parsed subcommand; exit code as the other commands (errors thrown, caught by Guard).
int RunPlacesCommand(const PlacesArgs& args);

}  // namespace recon
