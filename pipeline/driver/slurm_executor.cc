#include "pipeline/driver/slurm_executor.h"

#include <sys/statfs.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <set>
#include <sstream>
#include <thread>

#include "pipeline/core/error.h"
#include "pipeline/driver/stage_list.h"
#include "pipeline/io/file_util.h"

namespace recon {
namespace {

constexpr const char* kRecordHeader = "submission\tstage\tsession\tjob_id\ttask\tlog\n";

// Runs a shell command; stdout (and stderr when asked) in *out; returns the exit code (-1 when it
// could not be started or was killed).
int Shell(const std::string& command, std::string* out, bool with_stderr = false) {
  FILE* p = popen((command + (with_stderr ? " 2>&1" : " 2>/dev/null")).c_str(), "r");
  if (!p) return -1;
  std::array<char, 4096> buf;
  out->clear();
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) out->append(buf.data(), n);
  const int status = pclose(p);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string Trim(std::string s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
  size_t i = 0;
  while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
  return s.substr(i);
}

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(s);
  while (std::getline(in, cur, sep)) out.push_back(cur);
  return out;
}

std::string Join(const std::vector<std::string>& v, const std::string& sep) {
  std::string out;
  for (size_t i = 0; i < v.size(); ++i) out += (i ? sep : "") + v[i];
  return out;
}

// One line of submitted.tsv.
struct Record {
  std::string submission, stage, session, job_id, log;
  int task = 0;
};

std::string RecordPath(const JobSpec& job) { return JoinPath(SlurmDir(job), "submitted.tsv"); }

std::vector<Record> ReadRecords(const JobSpec& job) {
  std::vector<Record> out;
  if (!FileExists(RecordPath(job))) return out;
  std::istringstream in(ReadFileToString(RecordPath(job)));
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    const std::vector<std::string> f = Split(line, '\t');
    if (f.size() != 6) throw InputError(RecordPath(job), "expected 6 tab-separated fields, got: " + line);
    out.push_back({f[0], f[1], f[2], f[3], f[5], std::stoi(f[4])});
  }
  return out;
}

bool OnTmpfs(const std::string& path) {
  struct statfs st;
  if (statfs(path.c_str(), &st) != 0) return false;
  constexpr long kTmpfsMagic = 0x01021994, kRamfsMagic = 0x858458f6;
  return st.f_type == kTmpfsMagic || st.f_type == kRamfsMagic;
}

// The nearest existing folder of path (the workspace may not exist yet).
std::string ExistingAncestor(std::string path) {
  while (!path.empty() && path != "/" && !DirExists(path)) path = path.substr(0, path.rfind('/'));
  return path.empty() ? "/" : path;
}

std::vector<std::string> ThisHostNames() {
  std::vector<std::string> names = {"localhost"};
  char buf[256] = {0};
  if (gethostname(buf, sizeof(buf) - 1) == 0 && buf[0]) {
    names.push_back(buf);
    names.push_back(std::string(buf).substr(0, std::string(buf).find('.')));
  }
  return names;
}

std::string ExecutableDir() {
  char buf[4096];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  if (n <= 0) throw OutputError("/proc/self/exe", "cannot find the folder of the recon executables");
  const std::string exe(buf, static_cast<size_t>(n));
  return exe.substr(0, exe.rfind('/'));
}

std::string SubmissionId() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y%m%dT%H%M%SZ", std::gmtime(&t));
  return std::string(buf) + "-" + std::to_string(getpid());
}

// Refuses what the nodes could not run: sbatch missing, a workspace path sbatch cannot carry
// (#SBATCH lines have no quoting), a node-local workspace, a session folder named like ours.
void CheckSubmittable(const JobSpec& job, const SlurmOptions& slurm) {
  std::string out;
  if (Shell("command -v sbatch", &out) != 0)
    throw ConfigError("sbatch not found on PATH: --executor slurm needs the Slurm client commands", "--executor");
  const std::string& ws = job.job.workspace;
  if (ws.find_first_of(" \t\n'\"%") != std::string::npos)
    throw ConfigError("the workspace path '" + ws + "' has a space, quote or %, which #SBATCH lines cannot carry",
                      "job.workspace", job.file);
  if (job.FindSession("slurm"))
    throw ConfigError("a session named 'slurm' would share <workspace>/slurm with the executor's files",
                      "sessions.slurm", job.file);
  const std::string sinfo =
      "sinfo -h -N -o %N" + (slurm.partition.empty() ? std::string() : " -p " + Quote(slurm.partition));
  if (Shell(sinfo, &out) != 0) {
    Shell(sinfo, &out, true);
    const char* conf = std::getenv("SLURM_CONF");
    throw ConfigError(
        "sinfo failed (is slurmctld reachable? SLURM_CONF=" + std::string(conf ? conf : "unset") + "): " + Trim(out),
        "--executor");
  }
  std::vector<std::string> nodes;
  for (const std::string& n : Split(out, '\n'))
    if (!Trim(n).empty()) nodes.push_back(Trim(n));
  const std::string why = WorkspaceNotSharedReason(ws, OnTmpfs(ExistingAncestor(ws)), nodes, ThisHostNames());
  if (!why.empty()) throw ConfigError(why, "job.workspace", job.file);
  const int max_array = Shell("scontrol show config", &out) == 0 ? ParseMaxArraySize(out) : 0;
  if (max_array > 0 && job.sessions.size() > static_cast<size_t>(max_array))
    throw ConfigError("the job has " + std::to_string(job.sessions.size()) +
                          " sessions, but the cluster's MaxArraySize is " + std::to_string(max_array) +
                          " (array task ids are session positions): split the sessions over several job files",
                      "sessions", job.file);
}

int MemoryBaseMb(StageId stage) {
  switch (stage) {
    case StageId::kRefineBundle:
    case StageId::kFuseMap:
      return 2048;  // the whole session's poses, points and (fuse_map) voxel grid at once
    default:
      return 1024;  // one frame or pair per thread
  }
}

std::string StateOf(const std::map<std::string, TaskState>& states, const std::string& key, std::string* exit_code) {
  const auto it = states.find(key);
  if (it == states.end()) return "UNKNOWN";
  *exit_code = it->second.exit_code;
  return it->second.state;
}

}  // namespace

std::string SlurmDir(const JobSpec& job) { return JoinPath(job.job.workspace, "slurm"); }

std::vector<StageArray> PlanStageArrays(const JobSpec& job, const RunOptions& o, StageId from, StageId to) {
  std::vector<StageArray> arrays;
  for (size_t i = StageIndex(from); i <= StageIndex(to); ++i)
    arrays.push_back({AllStageDefs()[i]->id, {}, ArrayKind::kWhole, {}});
  for (const SessionSpec* s : SelectSessions(job, o.sessions)) {
    const int index = static_cast<int>(s - job.sessions.data());
    const std::vector<StageState> states = SessionStatus(job, *s, o);
    for (StageArray& a : arrays)
      if (o.force || states[StageIndex(a.stage)].freshness.state != Freshness::kUpToDate) a.tasks.push_back(index);
  }
  std::vector<StageArray> out;
  for (StageArray& a : arrays) {
    std::sort(a.tasks.begin(), a.tasks.end());
    if (!a.tasks.empty()) out.push_back(std::move(a));
  }
  return out;
}

std::string ArraySpec(const std::vector<int>& tasks) {
  std::vector<std::string> parts;
  for (size_t i = 0; i < tasks.size();) {
    size_t j = i;
    while (j + 1 < tasks.size() && tasks[j + 1] == tasks[j] + 1) ++j;
    parts.push_back(j == i ? std::to_string(tasks[i]) : std::to_string(tasks[i]) + "-" + std::to_string(tasks[j]));
    i = j + 1;
  }
  return Join(parts, ",");
}

std::vector<int> ParseArraySpec(const std::string& spec) {
  std::vector<int> out;
  std::string s = spec.substr(0, spec.find('%'));
  // squeue/scontrol write a pending array's tasks in brackets ("[0-1]") at times.
  s.erase(std::remove_if(s.begin(), s.end(), [](char c) { return c == '[' || c == ']'; }), s.end());
  for (const std::string& part : Split(s, ',')) {
    const size_t dash = part.find('-');
    char* end = nullptr;
    const long a = std::strtol(part.c_str(), &end, 10);
    if (part.empty() || end == part.c_str()) continue;  // not a task list (e.g. "(null)")
    const long b = dash == std::string::npos ? a : std::strtol(part.c_str() + dash + 1, nullptr, 10);
    for (long t = a; t <= b && t - a < 1000000; ++t) out.push_back(static_cast<int>(t));
  }
  return out;
}

SlurmOptions MergeSlurmOptions(const SlurmOptions& cli, const SlurmOptions& job) {
  SlurmOptions m = job;
  if (!cli.partition.empty()) m.partition = cli.partition;
  if (!cli.account.empty()) m.account = cli.account;
  if (!cli.time.empty()) m.time = cli.time;
  if (!cli.qos.empty()) m.qos = cli.qos;
  if (cli.cpus_per_task > 0) m.cpus_per_task = cli.cpus_per_task;
  if (cli.mem_mb > 0) m.mem_mb = cli.mem_mb;
  return m;
}

int CpusPerTask(const JobSpec& job, const RunOptions& o, const SlurmOptions& slurm) {
  if (slurm.cpus_per_task > 0) return slurm.cpus_per_task;
  const int threads = o.threads >= 0 ? o.threads : job.job.threads;
  return threads > 0 ? threads : 1;
}

int MemoryPerTaskMb(const JobSpec& job, StageId stage, const SlurmOptions& slurm) {
  return slurm.mem_mb > 0 ? slurm.mem_mb : MemoryBaseMb(stage) + job.job.depth_cache_mb;
}

std::string TaskLogPath(const std::string& submission_dir, StageId stage, int task) {
  return JoinPath(submission_dir, "logs/" + Identity(stage).name + "." + std::to_string(task) + ".log");
}

std::string ArrayName(const StageArray& a) {
  switch (a.kind) {
    case ArrayKind::kChunks:
      return Identity(a.stage).name + ".chunks";
    case ArrayKind::kMerge:
      return Identity(a.stage).name + ".merge";
    case ArrayKind::kWhole:
      break;
  }
  return Identity(a.stage).name;
}

std::string TaskLogPath(const std::string& submission_dir, const StageArray& a, int task) {
  return JoinPath(submission_dir, "logs/" + ArrayName(a) + "." + std::to_string(task) + ".log");
}

std::vector<StageArray> SplitIntoChunks(const JobSpec& job, const RunOptions& o, const StageArray& whole,
                                        const std::vector<StageArray>& arrays_before, int items_per_task) {
  const StageDef& def = StageDefinition(whole.stage);
  if (items_per_task <= 0 || !def.SupportsItems() || !def.item_bound) return {whole};
  StageArray rest{whole.stage, {}, ArrayKind::kWhole, {}}, chunks{whole.stage, {}, ArrayKind::kChunks, {}},
      merge{whole.stage, {}, ArrayKind::kMerge, {}};
  for (int t : whole.tasks) {
    bool bound_source_reruns = false;
    for (const StageArray& b : arrays_before)
      if (b.stage == def.item_bound_from && std::count(b.tasks.begin(), b.tasks.end(), t)) bound_source_reruns = true;
    const int64_t bound =
        bound_source_reruns ? -1 : def.item_bound(MakeStageContext(job, job.sessions[t], whole.stage, o));
    if (bound < 0) {
      rest.tasks.push_back(t);
      continue;
    }
    const int64_t n_chunks = std::max<int64_t>(1, (bound + items_per_task - 1) / items_per_task);
    for (int64_t c = 0; c < n_chunks; ++c) {
      chunks.tasks.push_back(static_cast<int>(chunks.chunks.size()));
      chunks.chunks.push_back({t, ChunkRange(c, items_per_task)});
    }
    merge.tasks.push_back(t);
  }
  std::vector<StageArray> out;
  for (StageArray* a : {&rest, &chunks, &merge})
    if (!a->tasks.empty()) out.push_back(std::move(*a));
  return out;
}

std::string ChunksText(const JobSpec& job, const StageArray& chunks) {
  std::string text;
  for (const ChunkTask& c : chunks.chunks)
    text +=
        job.sessions[c.session].name + " " + std::to_string(c.items.first) + ":" + std::to_string(c.items.last) + "\n";
  return text;
}

std::string SbatchScript(const JobSpec& job, const StageArray& array, const SbatchInputs& in) {
  const StageIdentity& st = Identity(array.stage);
  const std::string name = ArrayName(array);
  const bool chunks = array.kind == ArrayKind::kChunks;
  const std::string list = JoinPath(in.submission_dir, chunks ? name + ".txt" : std::string("sessions.txt"));
  std::ostringstream s;
  s << "#!/bin/bash\n"
    << "# rgbd-recon stage " << st.name << " of job " << job.job.name;
  if (chunks)
    s << ": array task i computes the session and items on line i+1 of " << name << ".txt.\n";
  else if (array.kind == ArrayKind::kMerge)
    s << ": array task i merges the item parts of the session on line i+1 of sessions.txt.\n";
  else
    s << ": array task i runs the session on line i+1 of sessions.txt.\n";
  s << "# Written by `recon run --executor slurm`; `recon status` reads what it submitted.\n"
    << "#SBATCH --job-name=recon-" << name << "\n"
    << "#SBATCH --array=" << ArraySpec(array.tasks) << "\n"
    << "#SBATCH --cpus-per-task=" << in.cpus_per_task << "\n"
    << "#SBATCH --mem=" << in.mem_mb << "M\n"
    << "#SBATCH --output=" << JoinPath(in.submission_dir, "logs/" + name + ".%a.log") << "\n";
  if (!in.slurm.partition.empty()) s << "#SBATCH --partition=" << in.slurm.partition << "\n";
  if (!in.slurm.account.empty()) s << "#SBATCH --account=" << in.slurm.account << "\n";
  if (!in.slurm.time.empty()) s << "#SBATCH --time=" << in.slurm.time << "\n";
  if (!in.slurm.qos.empty()) s << "#SBATCH --qos=" << in.slurm.qos << "\n";
  std::vector<std::string> deps;
  // aftercorr: task i waits for task i of each earlier array (satisfied when that has no task i).
  if (!in.dependencies.empty()) deps.push_back("aftercorr:" + Join(in.dependencies, ":"));
  // afterany: every task of those arrays has ended (chunks cannot be paired with sessions' tasks).
  if (!in.after_all.empty()) deps.push_back("afterany:" + Join(in.after_all, ":"));
  if (!deps.empty())
    s << "#SBATCH --dependency=" << Join(deps, ",") << "\n"
      << "#SBATCH --kill-on-invalid-dep=yes\n";
  s << "set -eu\n";
  if (chunks)
    s << "line=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" " << Quote(list) << ")\n"
      << "session=${line% *}\n"
      << "items=${line##* }\n";
  else
    s << "session=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" " << Quote(list) << ")\n";
  s << "if [ -z \"$session\" ]; then\n"
    << "  echo \"recon: no session for array task $SLURM_ARRAY_TASK_ID in " << list << "\" >&2\n"
    << "  exit 2\n"
    << "fi\n"
    << "# OpenMP follows the allocation (the stage's --threads too).\n"
    << "export OMP_NUM_THREADS=\"$SLURM_CPUS_PER_TASK\"\n"
    << "echo \"recon: " << name << " session $session" << (chunks ? ", items $items" : "")
    << ", task ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID} on $(hostname), "
       "$SLURM_CPUS_PER_TASK CPUs\"\n"
    << "exec " << Quote(JoinPath(in.bin_dir, st.binary)) << " --job " << Quote(in.job_file)
    << " --session \"$session\" --threads \"$SLURM_CPUS_PER_TASK\" --quiet";
  if (chunks) s << " --items \"$items\"";
  if (array.kind == ArrayKind::kMerge) s << " --merge";
  for (const std::string& o : in.overrides) s << " --set " << Quote(o);
  if (in.force && array.kind == ArrayKind::kWhole) s << " --force";
  s << "\n";
  return s.str();
}

std::string WorkspaceNotSharedReason(const std::string& workspace, bool on_tmpfs, const std::vector<std::string>& nodes,
                                     const std::vector<std::string>& this_host_names) {
  std::string local_why;
  if (on_tmpfs) local_why = "is on a tmpfs (memory of this machine)";
  for (const char* p : {"/tmp", "/var/tmp", "/dev/shm", "/run"})
    if (local_why.empty() && (workspace == p || workspace.rfind(std::string(p) + "/", 0) == 0))
      local_why = std::string("is under ") + p + ", which is local to each machine";
  if (local_why.empty()) return "";
  std::vector<std::string> others;
  for (const std::string& n : nodes)
    if (std::find(this_host_names.begin(), this_host_names.end(), n) == this_host_names.end()) others.push_back(n);
  if (others.empty() && !nodes.empty()) return "";  // a one-node cluster on this host
  return "the workspace " + workspace + " " + local_why + ", but the tasks run on " +
         (others.empty() ? std::string("nodes sinfo did not list") : "other nodes (" + Join(others, ", ") + ")") +
         ", which cannot see it: put job.workspace on a filesystem every node mounts (e.g. /home, /scratch)";
}

int ParseMaxArraySize(const std::string& text) {
  for (const std::string& line : Split(text, '\n')) {
    const size_t eq = line.find('=');
    if (eq == std::string::npos || Trim(line.substr(0, eq)) != "MaxArraySize") continue;
    try {
      return std::stoi(Trim(line.substr(eq + 1)));
    } catch (const std::exception&) {
      return 0;
    }
  }
  return 0;
}

std::map<std::string, TaskState> ParseScontrolJobs(const std::string& text) {
  std::map<std::string, TaskState> out;
  for (const std::string& line : Split(text, '\n')) {
    std::map<std::string, std::string> f;
    std::istringstream in(line);
    for (std::string tok; in >> tok;)
      if (const size_t eq = tok.find('='); eq != std::string::npos) f[tok.substr(0, eq)] = tok.substr(eq + 1);
    if (!f.count("ArrayJobId") || !f.count("ArrayTaskId") || !f.count("JobState")) continue;
    for (int t : ParseArraySpec(f["ArrayTaskId"]))
      out[f["ArrayJobId"] + "_" + std::to_string(t)] = {f["JobState"], f["ExitCode"]};
  }
  return out;
}

std::map<std::string, TaskState> ParseSacct(const std::string& text) {
  std::map<std::string, TaskState> out;
  for (const std::string& line : Split(text, '\n')) {
    const std::vector<std::string> f = Split(line, '|');
    if (f.size() < 3) continue;
    const size_t us = f[0].find('_');
    if (us == std::string::npos) continue;
    std::string tasks = f[0].substr(us + 1);
    if (!tasks.empty() && tasks.front() == '[') tasks = tasks.substr(1, tasks.find(']') - 1);
    // sacct writes "CANCELLED by 0": the first word is the state.
    for (int t : ParseArraySpec(tasks)) out[f[0].substr(0, us) + "_" + std::to_string(t)] = {Split(f[1], ' ')[0], f[2]};
  }
  return out;
}

std::vector<SubmittedTask> SlurmExecutor::Submitted(const JobSpec& job) const {
  std::map<std::pair<std::string, std::string>, Record> latest;  // (session, stage)
  for (const Record& r : ReadRecords(job)) latest[{r.session, r.stage}] = r;
  std::map<std::string, TaskState> states;
  std::set<std::string> asked;
  for (const auto& [key, r] : latest) {
    if (!asked.insert(r.job_id).second) continue;
    std::string out;
    std::map<std::string, TaskState> got;
    if (Shell("scontrol -o show job " + Quote(r.job_id), &out) == 0) got = ParseScontrolJobs(out);
    // slurmctld forgets finished jobs after MinJobAge; the accounting database (if any) keeps them.
    if (got.empty() && Shell("sacct -n -P -X -j " + Quote(r.job_id) + " -o JobID,State,ExitCode", &out) == 0)
      got = ParseSacct(out);
    states.insert(got.begin(), got.end());
  }
  std::vector<SubmittedTask> tasks;
  for (const SessionSpec& s : job.sessions)
    for (const StageDef* def : AllStageDefs()) {
      const auto it = latest.find({s.name, def->name()});
      if (it == latest.end()) continue;
      const Record& r = it->second;
      SubmittedTask t;
      t.session = s.name;
      t.stage = def->id;
      t.job_id = r.job_id + "_" + std::to_string(r.task);
      t.state = StateOf(states, t.job_id, &t.exit_code);
      t.log = r.log;
      tasks.push_back(t);
    }
  return tasks;
}

int SlurmExecutor::Cancel(const JobSpec& job) const {
  std::vector<std::string> ids;
  for (const SubmittedTask& t : Submitted(job))
    if (t.Active()) ids.push_back(t.job_id);
  // Chunk tasks (<stage>.chunks records) are no (session, stage) of Submitted(): their own states.
  std::set<std::string> chunk_jobs;
  for (const Record& r : ReadRecords(job))
    if (r.stage.size() > 7 && r.stage.compare(r.stage.size() - 7, 7, ".chunks") == 0) chunk_jobs.insert(r.job_id);
  for (const std::string& j : chunk_jobs) {
    std::string out;
    if (Shell("scontrol -o show job " + Quote(j), &out) != 0) continue;
    for (const auto& [key, st] : ParseScontrolJobs(out)) {
      SubmittedTask t;
      t.state = st.state;
      if (t.Active()) ids.push_back(key);
    }
  }
  if (ids.empty()) return 0;
  std::string out;
  if (Shell("scancel " + Join(ids, " "), &out, true) != 0) throw OutputError(RecordPath(job), "scancel failed: " + out);
  return static_cast<int>(ids.size());
}

int SlurmExecutor::Run(const JobSpec& job, const RunOptions& o, StageId from, StageId to) {
  const SlurmOptions slurm = MergeSlurmOptions(settings_.slurm, job.job.slurm);
  CheckSubmittable(job, slurm);
  const std::vector<const SessionSpec*> selected = SelectSessions(job, o.sessions);
  for (const SubmittedTask& t : Submitted(job))
    for (const SessionSpec* s : selected)
      if (t.Active() && t.session == s->name)
        throw ConfigError("session " + t.session + " still has stage " + Identity(t.stage).name + " " + t.state +
                              " as slurm job " + t.job_id + ": wait for it, or `recon cancel " + job.file + "` first",
                          "--executor");
  std::vector<StageArray> arrays;
  for (const StageArray& a : PlanStageArrays(job, o, from, to))
    for (StageArray& b : SplitIntoChunks(job, o, a, arrays, slurm.items_per_task)) arrays.push_back(std::move(b));
  if (arrays.empty()) {
    std::printf("slurm: every selected stage is up to date, nothing submitted\n");
    return kExitOk;
  }
  const std::string sub = JoinPath(SlurmDir(job), SubmissionId());
  MakeDirs(JoinPath(sub, "logs"));
  std::string names;
  for (const SessionSpec& s : job.sessions) names += s.name + "\n";
  WriteFileAtomic(JoinPath(sub, "sessions.txt"), names);

  SbatchInputs in;
  in.job_file = AbsolutePath(job.file);
  in.bin_dir = ExecutableDir();
  in.submission_dir = sub;
  in.slurm = slurm;
  in.cpus_per_task = CpusPerTask(job, o, slurm);
  in.overrides = settings_.overrides;
  in.force = o.force;
  std::string records = FileExists(RecordPath(job)) ? ReadFileToString(RecordPath(job)) : kRecordHeader;
  std::vector<std::string> ids, corr_ids;  // every array; those whose task ids are sessions
  for (const StageArray& a : arrays) {
    in.mem_mb = MemoryPerTaskMb(job, a.stage, slurm);
    const std::string script = JoinPath(sub, ArrayName(a) + ".sbatch");
    // Whole and merge arrays pair with the session arrays before them; chunks wait for every
    // earlier array (afterany), a merge for its chunks. The same stage's other arrays are not waited for.
    in.dependencies.clear();
    in.after_all.clear();
    for (size_t b = 0; b < ids.size(); ++b) {
      const StageArray& e = arrays[b];
      if (e.stage == a.stage && !(a.kind == ArrayKind::kMerge && e.kind == ArrayKind::kChunks)) continue;
      if (a.kind == ArrayKind::kChunks || e.kind == ArrayKind::kChunks)
        in.after_all.push_back(ids[b]);
      else
        in.dependencies.push_back(ids[b]);
    }
    if (a.kind == ArrayKind::kChunks) WriteFileAtomic(JoinPath(sub, ArrayName(a) + ".txt"), ChunksText(job, a));
    WriteFileAtomic(script, SbatchScript(job, a, in));
    std::string out;
    if (Shell("sbatch --parsable " + Quote(script), &out, true) != 0 || Trim(out).empty())
      throw OutputError(
          script, "sbatch failed (" + std::to_string(ids.size()) +
                      " earlier arrays of this submission stay queued; `recon cancel` removes them): " + Trim(out));
    const std::string id = Trim(out).substr(0, Trim(out).find(';'));  // "id;cluster" on multi-cluster sites
    std::vector<std::string> names_of;
    for (int t : a.tasks) {
      const int session = a.kind == ArrayKind::kChunks ? a.chunks[t].session : t;
      // Chunk tasks are recorded as <stage>.chunks (not a stage: status shows the merge task).
      records +=
          Join({sub.substr(sub.rfind('/') + 1), a.kind == ArrayKind::kChunks ? ArrayName(a) : Identity(a.stage).name,
                job.sessions[session].name, id, std::to_string(t), TaskLogPath(sub, a, t)},
               "\t") +
          "\n";
      if (names_of.empty() || names_of.back() != job.sessions[session].name)
        names_of.push_back(job.sessions[session].name);
    }
    // Recorded after each array, so that `recon cancel` finds what was submitted if a later one fails.
    WriteFileAtomic(RecordPath(job), records);
    std::printf("submitted %-24s slurm job %s array %s (%s)\n", ArrayName(a).c_str(), id.c_str(),
                ArraySpec(a.tasks).c_str(), Join(names_of, ", ").c_str());
    std::fflush(stdout);
    ids.push_back(id);
  }
  std::printf("slurm job ids: %s (scripts and logs in %s)\n", Join(ids, " ").c_str(), sub.c_str());
  if (!settings_.wait) return kExitOk;

  std::string out;
  while (Shell("squeue -h -o %i -j " + Join(ids, ","), &out) == 0 && !Trim(out).empty())
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  int code = kExitOk;
  for (const SubmittedTask& t : Submitted(job)) {
    if (std::find(ids.begin(), ids.end(), t.job_id.substr(0, t.job_id.find('_'))) == ids.end()) continue;
    const bool ok = t.state == "COMPLETED";
    if (!ok) code = kExitStageFailed;
    std::printf("%-24s %-20s %-10s %s%s\n", Identity(t.stage).name.c_str(), t.session.c_str(), t.state.c_str(),
                t.job_id.c_str(), ok ? "" : ("  exit " + t.exit_code + "  log " + t.log).c_str());
  }
  // A task can end COMPLETED 0:0 without having run its stage (a launch that failed on the node):
  // what counts is the stage folder's manifest.
  for (const SessionSpec* s : selected) {
    const std::vector<StageState> states = SessionStatus(job, *s, o);
    for (const StageArray& a : arrays)
      if (a.kind != ArrayKind::kChunks &&
          std::count(a.tasks.begin(), a.tasks.end(), static_cast<int>(s - job.sessions.data())) &&
          states[StageIndex(a.stage)].freshness.state != Freshness::kUpToDate) {
        code = kExitStageFailed;
        std::printf("%-24s %-20s not up to date after its task: %s\n", Identity(a.stage).name.c_str(), s->name.c_str(),
                    states[StageIndex(a.stage)].freshness.reason.c_str());
      }
  }
  return code;
}

}  // namespace recon
