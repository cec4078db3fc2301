#include "pipeline/config/job.h"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <map>
#include <set>
#include <thread>

#include "pipeline/config/stage_common.h"
#include "pipeline/io/file_util.h"

namespace recon {
namespace {

const std::vector<std::string> kTopKeys = {"schema_version", "job", "sessions", "stages"};
const std::vector<std::string> kSessionKeys = {
    "name",          "source",       "path",      "optional", "camera",          "depth_scale", "frames",
    "sensor_timing", "sensor_noise", "synthetic", "laser",    "synthetic_laser", "extrinsics",  "calibration_file"};
// Job spellings of SourceType, in enum order, then aliases.
const std::vector<std::pair<std::string, SourceType>> kSourceNames = {{"tum", SourceType::kTum},
                                                                      {"sevenscenes", SourceType::kSevenScenes},
                                                                      {"open3d", SourceType::kOpen3d},
                                                                      {"synthetic", SourceType::kSynthetic},
                                                                      {"uos", SourceType::kUos},
                                                                      {"clouds", SourceType::kClouds},
                                                                      {"points", SourceType::kPoints},
                                                                      {"synthetic_laser", SourceType::kSyntheticLaser},
                                                                      {"camera_lidar", SourceType::kCameraLidar},
                                                                      {"uos_scans", SourceType::kUos}};
const std::vector<std::string> kSources = [] {
  std::vector<std::string> v;
  for (const auto& [n, t] : kSourceNames) v.push_back(n);
  return v;
}();
const std::string kSourceList = "tum|sevenscenes|open3d|synthetic|uos|clouds|points|synthetic_laser|camera_lidar";

struct CameraFields {
  Intrinsics* k;
};
template <class V> void Visit(V& v, CameraFields& c) {
  v("fx", c.k->fx, "px", "focal length x", Positive());
  v("fy", c.k->fy, "px", "focal length y", Positive());
  v("cx", c.k->cx, "px", "principal point x");
  v("cy", c.k->cy, "px", "principal point y");
  v("width", c.k->width, "px", "image width", Min(1));
  v("height", c.k->height, "px", "image height", Min(1));
}

bool SafeSessionName(const std::string& n) {
  if (n.empty() || n == "." || n == ".." || n[0] == '.') return false;
  for (char c : n)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.')) return false;
  return n.find("..") == std::string::npos;
}

// Every key of a session map is a known one (the closest known key is suggested).
void CheckSessionKeys(const YAML::Node& n, const std::string& where, const std::string& file) {
  for (const auto& kv : n) {
    const std::string k = kv.first.as<std::string>();
    if (std::find(kSessionKeys.begin(), kSessionKeys.end(), k) == kSessionKeys.end()) {
      const std::string close = ClosestKey(k, kSessionKeys);
      throw ConfigError("unknown key" + (close.empty() ? std::string() : "; did you mean '" + close + "'?"),
                        where + "." + k, file, YamlLine(kv.first));
    }
  }
}

// `source`: present and known.
SourceType ParseSource(const YAML::Node& n, const YamlOptionReader& r, const std::string& key, const std::string& file,
                       int line) {
  if (!n["source"]) throw ConfigError("missing (one of " + kSourceList + ")", key + ".source", file, line);
  const std::string source = r.Parse<std::string>(n["source"], key + ".source");
  const auto it =
      std::find_if(kSourceNames.begin(), kSourceNames.end(), [&](const auto& p) { return p.first == source; });
  if (it == kSourceNames.end()) {
    const std::string close = ClosestKey(source, kSources);
    throw ConfigError("unknown source '" + source + "' (one of " + kSourceList + ")" +
                          (close.empty() ? "" : "; did you mean '" + close + "'?"),
                      key + ".source", file, YamlLine(n["source"]));
  }
  return it->second;
}

// `camera`: from_source, or the intrinsics {fx, fy, cx, cy, width, height, distortion}; either may carry
// depth_registration (a map with only that key keeps the camera from the source).
CameraSpec ParseCamera(const YAML::Node& c, const std::string& key, const std::string& file) {
  CameraSpec camera;
  if (c.IsScalar() && c.Scalar() == "from_source") {
    camera.from_source = true;
  } else if (c.IsMap()) {
    YamlOptionReader cr(c, key + ".camera", file);
    cr("depth_registration", camera.depth_registration, "",
       "none (depth already in the colour camera) or estimated (registered with the calibrate_extrinsics stage's "
       "colour_from_depth)",
       OneOf({"none", "estimated"}));
    bool any = false;
    for (const char* k : {"fx", "fy", "cx", "cy", "width", "height", "distortion"}) any = any || c[k];
    camera.from_source = !any;
    if (camera.from_source) {
      cr.Finish();
      return camera;
    }
    CameraFields f{&camera.intrinsics};
    Visit(cr, f);
    std::vector<double> dist;
    cr("distortion", dist, "", "k1 k2 p1 p2 k3 (OpenCV order)");
    cr.Finish();
    if (!dist.empty()) {
      if (dist.size() != 5)
        throw ConfigError("expected 5 values k1 k2 p1 p2 k3, got " + std::to_string(dist.size()),
                          key + ".camera.distortion", file, YamlLine(c["distortion"]));
      std::copy(dist.begin(), dist.end(), camera.intrinsics.distortion.begin());
    }
    // A partial camera block is refused: a default focal length or image size filled in
    // silently makes every pose wrong without any other sign.
    for (const char* k : {"fx", "fy", "cx", "cy", "width", "height"})
      if (!c[k])
        throw ConfigError(std::string("missing: a camera block gives all of fx, fy, cx, cy, width, height (or use "
                                      "camera: from_source)"),
                          key + ".camera." + k, file, YamlLine(c));
  } else {
    throw ConfigError("expected 'from_source' or a map {fx, fy, cx, cy, width, height, distortion}", key + ".camera",
                      file, YamlLine(c));
  }
  return camera;
}

// camera_lidar sessions: `extrinsics: {camera_from_lidar: [16 numbers, row-major]}` (the initial guess)
// and `calibration_file:` (KITTI calib or PJLab calib.txt, read by pipeline/calib when the stage runs).
void ParseCameraLidarKeys(const YAML::Node& n, YamlOptionReader& r, const std::string& key, const std::string& file,
                          const std::string& dir, SessionSpec* s) {
  for (const char* k : {"extrinsics", "calibration_file"})
    if (n[k] && s->source != SourceType::kCameraLidar)
      throw ConfigError("only sessions with source: camera_lidar take this key", key + "." + k, file, YamlLine(n[k]));
  if (const YAML::Node c = n["calibration_file"])
    s->calibration_file = AbsolutePath(JoinPath(dir, r.Parse<std::string>(c, key + ".calibration_file")));
  if (const YAML::Node e = n["extrinsics"]) {
    if (!e.IsMap() || !e["camera_from_lidar"] || e.size() != 1)
      throw ConfigError("expected {camera_from_lidar: [16 numbers, row-major 4x4]}", key + ".extrinsics", file,
                        YamlLine(e));
    const YAML::Node m = e["camera_from_lidar"];
    const std::string mk = key + ".extrinsics.camera_from_lidar";
    if (!m.IsSequence() || m.size() != 16)
      throw ConfigError("expected 16 numbers (row-major 4x4)", mk, file, YamlLine(m));
    for (const auto& v : m) s->camera_from_lidar.push_back(r.Parse<double>(v, mk));
    const double* t = s->camera_from_lidar.data();
    if (std::abs(t[12]) + std::abs(t[13]) + std::abs(t[14]) > 1e-9 || std::abs(t[15] - 1) > 1e-9)
      throw ConfigError("the last row must be 0 0 0 1", mk, file, YamlLine(m));
    double err = 0;  // R R^T - I
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        double d = 0;
        for (int k = 0; k < 3; ++k) d += t[4 * i + k] * t[4 * j + k];
        err += std::abs(d - (i == j ? 1 : 0));
      }
    if (err > 1e-3) throw ConfigError("the top-left 3x3 is not a rotation", mk, file, YamlLine(m));
  }
  if (s->source == SourceType::kCameraLidar && s->camera_from_lidar.empty() && s->calibration_file.empty())
    throw ConfigError(
        "missing: a camera_lidar session needs extrinsics: {camera_from_lidar: [...]} or "
        "calibration_file: (the initial guess)",
        key + ".extrinsics", file, YamlLine(n));
  if (s->source == SourceType::kCameraLidar && s->camera.from_source && s->calibration_file.empty())
    throw ConfigError("missing: a camera_lidar session needs a camera block or a calibration_file", key + ".camera",
                      file, YamlLine(n));
}

SessionSpec ParseSession(const YAML::Node& n, size_t index, const std::string& file, const std::string& dir) {
  const std::string where = "sessions[" + std::to_string(index) + "]";
  if (!n.IsMap()) throw ConfigError("expected a map with name, source, path", where, file, YamlLine(n));
  SessionSpec s;
  s.line = YamlLine(n);
  CheckSessionKeys(n, where, file);
  YamlOptionReader r(n, where, file);
  if (!n["name"]) throw ConfigError("missing (every session needs a name)", where + ".name", file, s.line);
  s.name = r.Parse<std::string>(n["name"], where + ".name");
  if (!SafeSessionName(s.name))
    throw ConfigError("session name '" + s.name +
                          "' is not a plain folder name (letters, digits, _ - . only; no '/', no '..', not hidden)",
                      where + ".name", file, YamlLine(n["name"]));
  const std::string key = "sessions." + s.name;
  s.source = ParseSource(n, r, key, file, s.line);
  if (n["path"]) {
    s.path = AbsolutePath(JoinPath(dir, r.Parse<std::string>(n["path"], key + ".path")));
  } else if (!IsRenderedSource(s.source)) {
    throw ConfigError("missing (the session folder)", key + ".path", file, s.line);
  }  // synthetic without a path: rendered into <workspace>/<session>/00_source (set by LoadJob)
  if (const YAML::Node o = n["optional"]) s.optional = r.Parse<bool>(o, key + ".optional");
  // Missing input data, not a malformed job: exit 3 (README), still naming the job's key and line.
  if (!IsRenderedSource(s.source) && !DirExists(s.path) && !s.optional)
    throw InputError(s.path, "session folder does not exist (" + file + ":" + std::to_string(YamlLine(n["path"])) +
                                 ": key '" + key + ".path'; optional: true skips a missing folder)");
  if (const YAML::Node c = n["camera"]) s.camera = ParseCamera(c, key, file);
  if (const YAML::Node d = n["depth_scale"]) {
    s.depth_scale = r.Parse<double>(d, key + ".depth_scale");
    if (s.depth_scale < 0)
      throw ConfigError("must be >= 0 (0 = the source's own)", key + ".depth_scale", file, YamlLine(d));
  }
  ReadOptions(n["frames"], key + ".frames", file, &s.frames);
  ReadOptions(n["sensor_timing"], key + ".sensor_timing", file, &s.sensor_timing);
  ReadOptions(n["sensor_noise"], key + ".sensor_noise", file, &s.sensor_noise);
  if (s.frames.last >= 0 && s.frames.last < s.frames.first)
    throw ConfigError(
        "last (" + std::to_string(s.frames.last) + ") is before first (" + std::to_string(s.frames.first) + ")",
        key + ".frames.last", file, YamlLine(n["frames"]));
  if (n["synthetic"] && !IsRenderedSource(s.source))
    throw ConfigError("only sessions with source: synthetic or synthetic_laser take synthetic options",
                      key + ".synthetic", file, YamlLine(n["synthetic"]));
  s.synthetic = n["synthetic"] ? YAML::Clone(n["synthetic"]) : YAML::Node();
  ParseCameraLidarKeys(n, r, key, file, dir, &s);
  if (n["laser"] && !IsLaserSource(s.source) && s.source != SourceType::kCameraLidar)
    throw ConfigError("only laser sessions (uos, clouds, points, synthetic_laser) take laser options", key + ".laser",
                      file, YamlLine(n["laser"]));
  ReadOptions(n["laser"], key + ".laser", file, &s.laser);
  CheckUnder(
      key + ".laser.", [&] { s.laser.Check(""); }, file, YamlLine(n["laser"]));
  if (n["synthetic_laser"] && s.source != SourceType::kSyntheticLaser)
    throw ConfigError("only sessions with source: synthetic_laser take synthetic_laser options",
                      key + ".synthetic_laser", file, YamlLine(n["synthetic_laser"]));
  s.synthetic_laser = n["synthetic_laser"] ? YAML::Clone(n["synthetic_laser"]) : YAML::Node();
  return s;
}

void ParseRoot(JobSpec* job, const std::vector<std::string>& known_stages);

}  // namespace

const char* SourceName(SourceType t) {
  for (const auto& [n, v] : kSourceNames)
    if (v == t) return n.c_str();
  return "?";
}
bool IsLaserSource(SourceType t) {
  return t == SourceType::kUos || t == SourceType::kClouds || t == SourceType::kPoints ||
         t == SourceType::kSyntheticLaser;
}
bool IsRenderedSource(SourceType t) { return t == SourceType::kSynthetic || t == SourceType::kSyntheticLaser; }

void LaserImageOptions::Check(const std::string& prefix) const {
  if (layout != "organised" && layout != "rings" && layout != "spherical")
    throw ConfigError("must be organised, rings or spherical, got '" + layout + "'", prefix + "layout");
  if (!(elevation_max_deg > elevation_min_deg))
    throw ConfigError("must be > elevation_min_deg (" + std::to_string(elevation_min_deg) + ")",
                      prefix + "elevation_max_deg");
  if (max_range_m > 0 && !(max_range_m > min_range_m))
    throw ConfigError("must be > min_range_m (" + std::to_string(min_range_m) + ") or 0", prefix + "max_range_m");
  if (!(resolution_deg > 0)) throw ConfigError("must be > 0 deg", prefix + "resolution_deg");
}

const SessionSpec* JobSpec::FindSession(const std::string& name) const {
  for (const auto& s : sessions)
    if (s.name == name) return &s;
  return nullptr;
}
std::string JobSpec::SessionDir(const SessionSpec& s) const { return JoinPath(job.workspace, s.name); }
YAML::Node JobSpec::StageNode(const std::string& stage) const {
  auto it = stages.find(stage);
  if (it == stages.end()) return YAML::Node();
  if (!it->second.IsMap()) return it->second;
  // The stage's own options only: the common keys are the framework's (stage_common.h).
  YAML::Node own(YAML::NodeType::Map);
  bool stripped = false;
  for (const auto& kv : it->second) {
    if (kv.first.IsScalar() && IsStageCommonKey(kv.first.Scalar()))
      stripped = true;
    else
      own[kv.first] = kv.second;
  }
  return stripped ? own : it->second;
}

bool IsStageCommonKey(const std::string& key) {
  static const std::vector<OptionRow> rows = ListOptions("", StageCommonOptions{});
  for (const OptionRow& r : rows)
    if (r.key == key) return true;
  return false;
}

StageCommonOptions StageCommonOptionsFromJob(const JobSpec& job, const std::string& stage) {
  StageCommonOptions o;
  auto it = job.stages.find(stage);
  if (it == job.stages.end() || !it->second.IsMap()) return o;
  YAML::Node common(YAML::NodeType::Map);
  for (const auto& kv : it->second)
    if (kv.first.IsScalar() && IsStageCommonKey(kv.first.Scalar())) common[kv.first] = kv.second;
  ReadOptions(common, "stages." + stage, job.file, &o);
  return o;
}

void ApplyOverride(YAML::Node* root, const std::string& assignment) {
  const size_t eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw ConfigError("expected key.path=value, got '" + assignment + "'", "", "--set");
  const std::string path = assignment.substr(0, eq), value = assignment.substr(eq + 1);
  std::vector<std::string> parts;
  for (size_t a = 0, b; a <= path.size(); a = b + 1) {
    b = path.find('.', a);
    if (b == std::string::npos) b = path.size();
    parts.push_back(path.substr(a, b - a));
  }
  for (const auto& p : parts)
    if (p.empty()) throw ConfigError("empty component in key path", path, "--set");
  YAML::Node parsed;
  try {
    parsed = YAML::Load(value);
  } catch (const YAML::Exception& e) {
    throw ConfigError(std::string("value is not valid YAML: ") + e.what(), path, "--set");
  }
  YAML::Node cur = *root;
  size_t i = 0;
  if (parts[0] == "sessions") {
    if (parts.size() < 3) throw ConfigError("address sessions as sessions.<name>.<key>", path, "--set");
    YAML::Node list = (*root)["sessions"];
    bool found = false;
    if (list && list.IsSequence())
      for (auto s : list)
        if (s.IsMap() && s["name"] && s["name"].IsScalar() && s["name"].Scalar() == parts[1]) {
          cur.reset(s);
          found = true;
        }
    if (!found) throw ConfigError("no session named '" + parts[1] + "'", path, "--set");
    i = 2;
  }
  for (; i + 1 < parts.size(); ++i) {
    YAML::Node next = cur[parts[i]];
    if (!next || next.IsNull()) {
      cur[parts[i]] = YAML::Node(YAML::NodeType::Map);
      next = cur[parts[i]];
    }
    if (!next.IsMap()) throw ConfigError("'" + parts[i] + "' is not a map", path, "--set");
    cur.reset(next);
  }
  cur[parts.back()] = parsed;
}

void RethrowAgainstOverride(const ConfigError& e, const std::vector<std::string>& overrides) {
  for (auto it = overrides.rbegin(); it != overrides.rend(); ++it) {  // the last --set of a key wins
    const std::string k = it->substr(0, it->find('='));
    if (!e.key().empty() && (e.key() == k || e.key().rfind(k + ".", 0) == 0))
      throw ConfigError(e.message(), e.key(), "--set " + *it);
  }
}

void CheckDuplicateKeys(const YAML::Node& n, const std::string& path, const std::string& file) {
  if (n.IsSequence()) {
    for (size_t i = 0; i < n.size(); ++i) CheckDuplicateKeys(n[i], path + "[" + std::to_string(i) + "]", file);
    return;
  }
  if (!n.IsMap()) return;
  // yaml-cpp keeps every pair of a map with a repeated key but looks up only the first.
  std::map<std::string, int> seen;  // key -> line
  for (const auto& kv : n) {
    if (!kv.first.IsScalar()) continue;
    const std::string k = kv.first.Scalar();
    const auto [it, fresh] = seen.emplace(k, YamlLine(kv.first));
    if (!fresh)
      throw ConfigError("duplicate key (first at line " + std::to_string(it->second) + ", again at line " +
                            std::to_string(YamlLine(kv.first)) + "); YAML keeps only one of them",
                        KeyPath(path, k), file, YamlLine(kv.first));
    CheckDuplicateKeys(kv.second, KeyPath(path, k), file);
  }
}

JobSpec LoadJobFromString(const std::string& text, const std::string& file, const std::vector<std::string>& overrides,
                          const std::vector<std::string>& known_stages) {
  JobSpec job;
  job.file = file;
  job.dir = AbsolutePath(ParentDir(file));
  try {
    job.root = YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    throw ConfigError(std::string("not valid YAML: ") + e.msg, "", file, e.mark.line + 1);
  }
  if (!job.root.IsMap()) throw ConfigError("a job file is a map with schema_version, job, sessions, stages", "", file);
  CheckDuplicateKeys(job.root, "", file);
  for (const auto& o : overrides) ApplyOverride(&job.root, o);
  try {
    ParseRoot(&job, known_stages);
  } catch (const ConfigError& e) {
    // An error in an overridden key is reported against the --set that put it there.
    RethrowAgainstOverride(e, overrides);
    throw;
  }
  return job;
}

namespace {
void ParseRoot(JobSpec* job_out, const std::vector<std::string>& known_stages) {
  JobSpec& job = *job_out;
  const std::string& file = job.file;
  const YAML::Node& root = job.root;
  for (const auto& kv : root) {
    const std::string k = kv.first.as<std::string>();
    if (std::find(kTopKeys.begin(), kTopKeys.end(), k) == kTopKeys.end()) {
      const std::string close = ClosestKey(k, kTopKeys);
      throw ConfigError("unknown top-level key" + (close.empty() ? std::string() : "; did you mean '" + close + "'?"),
                        k, file, YamlLine(kv.first));
    }
  }
  YamlOptionReader top(root, "", file);
  if (!root["schema_version"])
    throw ConfigError("missing (this build reads schema_version 1)", "schema_version", file, 1);
  job.schema_version = top.Parse<int>(root["schema_version"], "schema_version");
  if (job.schema_version != kJobSchemaVersion)
    throw ConfigError("schema_version " + std::to_string(job.schema_version) + " is not supported (this build reads " +
                          std::to_string(kJobSchemaVersion) + ")",
                      "schema_version", file, YamlLine(root["schema_version"]));
  ReadOptions(root["job"], "job", file, &job.job);
  CheckThreads(job.job.threads, "job.threads", file, root["job"] ? YamlLine(root["job"]["threads"]) : 0);
  if (job.job.workspace.empty()) throw ConfigError("must not be empty", "job.workspace", file, YamlLine(root["job"]));
  job.job.workspace = AbsolutePath(JoinPath(job.dir, job.job.workspace));

  const YAML::Node sessions = root["sessions"];
  if (!sessions || !sessions.IsSequence() || sessions.size() == 0)
    throw ConfigError("expected a non-empty list of sessions", "sessions", file, YamlLine(sessions));
  std::set<std::string> names;
  for (size_t i = 0; i < sessions.size(); ++i) {
    SessionSpec s = ParseSession(sessions[i], i, file, job.dir);
    if (!names.insert(s.name).second)
      throw ConfigError("duplicate session name '" + s.name + "'", "sessions[" + std::to_string(i) + "].name", file,
                        s.line);
    if (s.path.empty()) s.path = JoinPath(JoinPath(job.job.workspace, s.name), "00_source");
    if (!IsRenderedSource(s.source) && !DirExists(s.path)) {  // optional and absent
      job.skipped_sessions.push_back(s.name + " (" + s.path + " not found)");
      continue;
    }
    job.sessions.push_back(std::move(s));
  }
  if (const YAML::Node st = root["stages"]) {
    if (!st.IsMap() && !st.IsNull())
      throw ConfigError("expected a map of stage sections", "stages", file, YamlLine(st));
    if (st.IsMap())
      for (const auto& kv : st) {
        const std::string k = kv.first.as<std::string>();
        if (std::find(known_stages.begin(), known_stages.end(), k) == known_stages.end()) {
          const std::string close = ClosestKey(k, known_stages);
          throw ConfigError("unknown stage" + (close.empty() ? std::string() : "; did you mean '" + close + "'?"),
                            "stages." + k, file, YamlLine(kv.first));
        }
        job.stages[k] = kv.second;
      }
  }
}
}  // namespace

void CheckThreads(int threads, const std::string& key, const std::string& file, int line) {
  const int cores = std::max(1u, std::thread::hardware_concurrency());
  if (threads > kMaxThreadsPerCore * cores)
    throw ConfigError("at most " + std::to_string(kMaxThreadsPerCore * cores) + " threads (" +
                          std::to_string(kMaxThreadsPerCore) + " x the " + std::to_string(cores) +
                          " cores of this machine), got " + std::to_string(threads) + "; 0 = all cores",
                      key, file, line);
}

JobSpec LoadJob(const std::string& path, const std::vector<std::string>& overrides,
                const std::vector<std::string>& known_stages) {
  if (DirExists(path)) throw ConfigError("is a folder, not a job file (give the .yaml file)", "", path);
  struct stat st;
  if (::stat(path.c_str(), &st) != 0)
    throw ConfigError(errno == ENOENT ? "job file not found" : std::string("cannot read: ") + std::strerror(errno), "",
                      path);
  if (!FileExists(path)) throw ConfigError("not a regular file", "", path);
  if (::access(path.c_str(), R_OK) != 0)
    throw ConfigError(std::string("cannot read: ") + std::strerror(errno), "", path);
  return LoadJobFromString(ReadFileToString(path), path, overrides, known_stages);
}

void EmitJobHead(YAML::Emitter* e, const JobSpec& job) {
  *e << YAML::Key << "schema_version" << YAML::Value << job.schema_version;
  JobOptions jo = job.job;
  *e << YAML::Key << "job" << YAML::Value;
  EmitOptions(e, jo);
  *e << YAML::Key << "sessions" << YAML::Value << YAML::BeginSeq;
  for (const auto& s : job.sessions) {
    *e << YAML::BeginMap;
    *e << YAML::Key << "name" << YAML::Value << s.name;
    *e << YAML::Key << "source" << YAML::Value << SourceName(s.source);
    *e << YAML::Key << "path" << YAML::Value << s.path;
    *e << YAML::Key << "optional" << YAML::Value << (s.optional ? "true" : "false");
    if (s.camera.from_source && s.camera.depth_registration == "none") {
      *e << YAML::Key << "camera" << YAML::Value << "from_source";
    } else if (s.camera.from_source) {
      *e << YAML::Key << "camera" << YAML::Value << YAML::BeginMap;
      *e << YAML::Key << "depth_registration" << YAML::Value << s.camera.depth_registration << YAML::EndMap;
    } else {
      const Intrinsics& k = s.camera.intrinsics;
      *e << YAML::Key << "camera" << YAML::Value << YAML::BeginMap;
      *e << YAML::Key << "fx" << YAML::Value << k.fx << YAML::Key << "fy" << YAML::Value << k.fy;
      *e << YAML::Key << "cx" << YAML::Value << k.cx << YAML::Key << "cy" << YAML::Value << k.cy;
      *e << YAML::Key << "width" << YAML::Value << k.width << YAML::Key << "height" << YAML::Value << k.height;
      *e << YAML::Key << "distortion" << YAML::Value << YAML::Flow << YAML::BeginSeq;
      for (double d : k.distortion) *e << d;
      *e << YAML::EndSeq;
      if (s.camera.depth_registration != "none")
        *e << YAML::Key << "depth_registration" << YAML::Value << s.camera.depth_registration;
      *e << YAML::EndMap;
    }
    *e << YAML::Key << "depth_scale" << YAML::Value << s.depth_scale;
    FrameRangeOptions fr = s.frames;
    *e << YAML::Key << "frames" << YAML::Value;
    EmitOptions(e, fr);
    SensorTiming st = s.sensor_timing;
    *e << YAML::Key << "sensor_timing" << YAML::Value;
    EmitOptions(e, st);
    PointNoiseModel sn = s.sensor_noise;
    *e << YAML::Key << "sensor_noise" << YAML::Value;
    EmitOptions(e, sn);
    if (s.synthetic && !s.synthetic.IsNull()) *e << YAML::Key << "synthetic" << YAML::Value << s.synthetic;
    if (IsLaserSource(s.source)) {  // only laser sessions: the head of RGB-D jobs stays as it was
      LaserImageOptions lo = s.laser;
      *e << YAML::Key << "laser" << YAML::Value;
      EmitOptions(e, lo);
    }
    if (s.synthetic_laser && !s.synthetic_laser.IsNull())
      *e << YAML::Key << "synthetic_laser" << YAML::Value << s.synthetic_laser;
    if (s.source == SourceType::kCameraLidar) {
      LaserImageOptions lo = s.laser;
      *e << YAML::Key << "laser" << YAML::Value;
      EmitOptions(e, lo);
      if (!s.calibration_file.empty()) *e << YAML::Key << "calibration_file" << YAML::Value << s.calibration_file;
      if (!s.camera_from_lidar.empty()) {
        *e << YAML::Key << "extrinsics" << YAML::Value << YAML::BeginMap << YAML::Key << "camera_from_lidar"
           << YAML::Value << YAML::Flow << YAML::BeginSeq;
        for (double v : s.camera_from_lidar) *e << v;
        *e << YAML::EndSeq << YAML::EndMap;
      }
    }
    *e << YAML::EndMap;
  }
  *e << YAML::EndSeq;
}

}  // namespace recon
