// The bad-input matrix of issue 22, run through the real executable (build/bin/recon) on small
// copies of real sessions (tum_fr1_desk_9frames, open3d_testdata_rgbd) made wrong in one way
// each. Every case asserts the exit code, a message naming the file / key / line, that the stage
// that failed (and every later one) has no manifest, and that what earlier stages computed is
// kept (their manifests byte-identical to before the failing run).
#include <gtest/gtest.h>
#include <libdeflate.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <thread>

#include <csignal>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "pipeline/io/file_util.h"
#include "pipeline/io/workspace_lock.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {
namespace fs = std::filesystem;
using testing::ReadText;
using testing::RunRecon;
using testing::TempDir;
using testing::WriteText;

const char* kStageFolders[] = {"10_frames", "20_features", "30_correspondences", "40_pairwise", "50_refined", "60_map"};

// Replaces the text file's line that contains `needle` (the first) by `replacement`.
void ReplaceLine(const std::string& file, const std::string& needle, const std::string& replacement) {
  std::istringstream in(ReadText(file));
  std::string out, line;
  bool done = false;
  while (std::getline(in, line)) {
    if (!done && line.find(needle) != std::string::npos) {
      line = replacement;
      done = true;
    }
    out += line + "\n";
  }
  ASSERT_TRUE(done) << needle << " not in " << file;
  WriteText(file, out);
}
// The n-th (0-based) data line of a list file (comments skipped).
std::string DataLine(const std::string& file, int n) {
  std::istringstream in(ReadText(file));
  std::string line;
  for (int k = 0; std::getline(in, line);)
    if (!line.empty() && line[0] != '#' && k++ == n) return line;
  return "";
}
std::string Field(const std::string& line, int i) {
  std::istringstream ss(line);
  std::string f;
  for (int k = 0; k <= i; ++k) ss >> f;
  return f;
}
void Truncate(const std::string& file, double keep) {
  const std::string s = ReadText(file);
  WriteText(file, s.substr(0, static_cast<size_t>(s.size() * keep)));
}
// A PNG whose IHDR claims w x h (CRC fixed, so only the size is wrong).
void ClaimPngSize(const std::string& file, uint32_t w, uint32_t h) {
  std::string s = ReadText(file);
  auto be = [&](size_t at, uint32_t v) {
    for (int i = 0; i < 4; ++i) s[at + i] = static_cast<char>((v >> (24 - 8 * i)) & 0xff);
  };
  be(16, w);
  be(20, h);
  const uint32_t crc = libdeflate_crc32(0, s.data() + 12, 17);
  be(29, crc);
  WriteText(file, s);
}
// A JPEG whose SOF claims w x h.
void ClaimJpegSize(const std::string& file, uint16_t w, uint16_t h) {
  std::string s = ReadText(file);
  for (size_t i = 2; i + 9 < s.size(); ++i)
    if (static_cast<uint8_t>(s[i]) == 0xff && (static_cast<uint8_t>(s[i + 1]) & 0xf0) == 0xc0 &&
        static_cast<uint8_t>(s[i + 1]) != 0xc4 && static_cast<uint8_t>(s[i + 1]) != 0xc8 &&
        static_cast<uint8_t>(s[i + 1]) != 0xcc) {
      s[i + 5] = static_cast<char>(h >> 8);
      s[i + 6] = static_cast<char>(h & 0xff);
      s[i + 7] = static_cast<char>(w >> 8);
      s[i + 8] = static_cast<char>(w & 0xff);
      WriteText(file, s);
      return;
    }
  FAIL() << "no SOF marker in " << file;
}
std::string FirstFile(const std::string& dir, const std::string& ext) {
  std::vector<std::string> v;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ext) v.push_back(e.path().string());
  std::sort(v.begin(), v.end());
  return v.empty() ? "" : v[v.size() / 2];
}

// A copy of a session folder whose text files are copied and whose image folders are symbolic
// links to the original (cheap); Own() turns such a link into a real copy before a case alters it.
void LinkCopy(const std::string& from, const std::string& to) {
  fs::create_directories(to);
  for (const auto& e : fs::directory_iterator(from)) {
    const fs::path dst = fs::path(to) / e.path().filename();
    if (e.is_directory())
      fs::create_directory_symlink(e.path(), dst);
    else
      fs::copy_file(e.path(), dst);
  }
}
void Own(const std::string& dir) {
  if (!fs::is_symlink(dir)) return;
  const fs::path target = fs::read_symlink(dir);
  fs::remove(dir);
  fs::copy(target, dir, fs::copy_options::recursive);
}

struct Case {
  std::string name;
  std::string dataset = "tum";  // tum | open3d
  // Makes the copy wrong: root holds data/ (the session folder) and job.yaml.
  std::function<void(const std::string& root)> mutate;
  std::string args = "run job.yaml --until extract_frames";
  int exit_code = 3;
  std::vector<std::string> expect;  // substrings of the output (file names relative to root ok)
  std::string prior_until;          // a good run up to this stage first (its results must be kept)
  std::string failing_folder;       // the stage folder that must have no manifest ("" = none at all)
  std::string then;                 // afterwards this command must succeed (exit 0), e.g. a plain resume
};

std::string Job(const std::string& session_extra = "", const std::string& tail = "",
                const std::string& source = "tum") {
  return "schema_version: 1\njob: {workspace: ws, threads: 2}\nsessions:\n  - name: s\n    source: " + source +
         "\n    path: data\n" + session_extra + tail;
}
const std::string kTumCamera = "    camera: {fx: 517.3, fy: 516.5, cx: 318.6, cy: 255.3, width: 640, height: 480}\n";

class BadInputMatrix : public ::testing::Test {
 protected:
  static std::string tum_, open3d_;
  static void SetUpTestSuite() {
    tum_ = testing::SharedDataset("tum_fr1_desk_9frames");
    open3d_ = testing::SharedDataset("open3d_testdata_rgbd");
  }

  // Runs one case in a fresh copy; returns false (with failures recorded) when it does not hold.
  void Run(const Case& c) {
    SCOPED_TRACE(c.name);
    TempDir dir;
    const std::string root = dir.path(), data = dir / "data";
    LinkCopy(c.dataset == "open3d" ? open3d_ : tum_, data);
    WriteText(dir / "job.yaml", c.dataset == "open3d" ? Job("", "", "open3d") : Job(kTumCamera));
    std::string out;
    std::map<std::string, std::string> kept;  // manifest path -> content before the failing run
    if (!c.prior_until.empty()) {
      ASSERT_EQ(RunCommandIn(root, "run job.yaml --quiet --until " + c.prior_until, &out), 0) << out;
      for (const char* f : kStageFolders) {
        const std::string m = dir / ("ws/s/" + std::string(f) + "/manifest.yaml");
        if (FileExists(m)) kept[m] = ReadText(m);
      }
    }
    c.mutate(root);
    const int rc = RunCommandIn(root, c.args + " --quiet", &out);
    EXPECT_EQ(rc, c.exit_code) << out;
    for (const std::string& e : c.expect) EXPECT_NE(out.find(e), std::string::npos) << "'" << e << "' not in:\n" << out;
    EXPECT_EQ(out.find("libpng"), std::string::npos) << "a decoder's own noise on the output:\n" << out;
    bool after_failing = c.failing_folder.empty();
    for (const char* f : kStageFolders) {
      after_failing = after_failing || c.failing_folder == f;
      const std::string m = dir / ("ws/s/" + std::string(f) + "/manifest.yaml");
      if (after_failing) {
        EXPECT_FALSE(FileExists(m)) << "a failed run left " << m;
      } else if (kept.count(m)) {
        EXPECT_EQ(ReadText(m), kept[m]) << "earlier result lost: " << m;
      }
    }
    if (!c.then.empty()) EXPECT_EQ(RunCommandIn(root, c.then + " --quiet", &out), 0) << c.then << ":\n" << out;
    // No temporary file of an atomic write is left anywhere.
    if (fs::exists(dir / "ws"))
      for (const auto& e : fs::recursive_directory_iterator(dir / "ws"))
        EXPECT_FALSE(IsTempFileName(e.path().filename().string())) << e.path();
  }
  static int RunCommandIn(const std::string& dir, const std::string& args, std::string* out) {
    return testing::RunCommand("cd '" + dir + "' && " + testing::BinPath("recon") + " " + args, out);
  }
  // The cases are independent (one folder each) and mostly wait on process start-up: 4 at a time.
  void RunAll(const std::vector<Case>& cases) {
    std::atomic<size_t> next{0};
    std::vector<std::thread> workers;
    for (int w = 0; w < 4; ++w)
      workers.emplace_back([&] {
        for (size_t i; (i = next++) < cases.size();) Run(cases[i]);
      });
    for (std::thread& t : workers) t.join();
    ::testing::Test::RecordProperty("cases", static_cast<int>(cases.size()));
  }
};
std::string BadInputMatrix::tum_, BadInputMatrix::open3d_;

auto JobText(const std::string& text) {
  return [text](const std::string& root) { WriteText(root + "/job.yaml", text); };
}
auto Noop() {
  return [](const std::string&) {};
}

// ---- the job file and the command line: exit 2, file:line and key ----
TEST_F(BadInputMatrix, JobAndCommandLine) {
  if (tum_.empty()) GTEST_SKIP() << "SKIPPED: ../shared/data/tum_fr1_desk_9frames not found";
  const std::string cam = kTumCamera;
  std::vector<Case> cases = {
      {"duplicate top-level key",
       "tum",
       JobText("schema_version: 1\n" + Job(cam)),
       "run job.yaml",
       2,
       {"job.yaml:2", "schema_version", "first at line 1, again at line 2"}},
      {"two stages: blocks",
       "tum",
       JobText(Job(cam, "stages:\n  extract_frames: {max_frames: 3}\nstages:\n  extract_frames: {max_frames: 4}\n")),
       "run job.yaml",
       2,
       {"job.yaml:10", "'stages'", "first at line 8"}},
      {"duplicate key in a session",
       "tum",
       JobText(Job(cam + "    path: elsewhere\n")),
       "run job.yaml",
       2,
       {"job.yaml:8", "sessions[0].path", "first at line 6"}},
      {"duplicate key in a stage section",
       "tum",
       JobText(Job(cam, "stages:\n  extract_frames:\n    max_frames: 3\n    max_frames: 4\n")),
       "run job.yaml",
       2,
       {"job.yaml:11", "stages.extract_frames.max_frames", "first at line 10"}},
      {"camera without fy",
       "tum",
       JobText(Job("    camera: {fx: 517.3, cx: 318.6, cy: 255.3, width: 640, height: 480}\n")),
       "run job.yaml",
       2,
       {"job.yaml:7", "sessions.s.camera.fy", "missing"}},
      {"camera without width",
       "tum",
       JobText(Job("    camera: {fx: 517.3, fy: 516, cx: 318.6, cy: 255.3, height: 480}\n")),
       "run job.yaml",
       2,
       {"sessions.s.camera.width", "missing"}},
      {"camera with 2 distortion values",
       "tum",
       JobText(Job("    camera: {fx: 1, fy: 1, cx: 1, cy: 1, width: 640, height: 480, distortion: [1, 2]}\n")),
       "run job.yaml",
       2,
       {"sessions.s.camera.distortion", "expected 5 values"}},
      {"camera fx negative",
       "tum",
       JobText(Job("    camera: {fx: -1, fy: 1, cx: 1, cy: 1, width: 640, height: 480}\n")),
       "run job.yaml",
       2,
       {"sessions.s.camera.fx"}},
      {"job.threads 100000",
       "tum",
       JobText("schema_version: 1\njob: {workspace: ws,\n      threads: 100000}\nsessions:\n  - {name: s, source: tum, "
               "path: data}\n"),
       "run job.yaml",
       2,
       {"job.yaml:3", "job.threads", "at most"}},
      {"--threads 100000", "tum", Noop(), "run job.yaml --threads 100000", 2, {"--threads", "at most"}},
      {"--set job.threads=40000",
       "tum",
       Noop(),
       "run job.yaml --set job.threads=40000",
       2,
       {"--set job.threads=40000", "at most"}},
      {"job.threads negative",
       "tum",
       JobText("schema_version: 1\njob: {workspace: ws, threads: -3}\nsessions:\n  - "
               "{name: s, source: tum, path: data}\n"),
       "run job.yaml",
       2,
       {"job.yaml:2", "job.threads"}},
      {"--set stage option out of range",
       "tum",
       Noop(),
       "run job.yaml --set stages.extract_frames.max_depth_m=-1",
       2,
       {"--set stages.extract_frames.max_depth_m=-1", "stages.extract_frames.max_depth_m"}},
      {"--set unknown stage key",
       "tum",
       Noop(),
       "run job.yaml --set stages.extract_frames.max_frame=3",
       2,
       {"--set stages.extract_frames.max_frame=3", "did you mean 'max_frames'"}},
      {"--set not YAML", "tum", Noop(), "run job.yaml --set 'job.threads=[1'", 2, {"--set", "not valid YAML"}},
      {"--set unknown session",
       "tum",
       Noop(),
       "run job.yaml --set sessions.nope.depth_scale=1",
       2,
       {"--set", "no session named 'nope'"}},
      {"--set without =", "tum", Noop(), "run job.yaml --set job.threads", 2, {"--set", "expected key.path=value"}},
      {"stage option error on its own line",
       "tum",
       JobText(Job(cam, "stages:\n  extract_frames:\n    max_frames: 3\n    max_depth_m: -2\n")),
       "run job.yaml",
       2,
       {"job.yaml:11", "stages.extract_frames.max_depth_m"}},
      {"unknown stage option",
       "tum",
       JobText(Job(cam, "stages:\n  extract_frames:\n    max_frame: 3\n")),
       "run job.yaml",
       2,
       {"job.yaml:10", "did you mean 'max_frames'"}},
      {"wrong type",
       "tum",
       JobText(Job(cam, "stages:\n  extract_frames: {max_frames: many}\n")),
       "run job.yaml",
       2,
       {"job.yaml:9", "stages.extract_frames.max_frames", "expected"}},
      {"unknown top-level key",
       "tum",
       JobText(Job(cam, "stagse: {}\n")),
       "run job.yaml",
       2,
       {"job.yaml:8", "did you mean 'stages'"}},
      {"unknown stage",
       "tum",
       JobText(Job(cam, "stages:\n  extract_frame: {}\n")),
       "run job.yaml",
       2,
       {"job.yaml:9", "did you mean 'extract_frames'"}},
      {"not YAML",
       "tum",
       JobText("schema_version: 1\nsessions: [\n"),
       "run job.yaml",
       2,
       {"job.yaml", "not valid YAML"}},
      {"newer schema",
       "tum",
       JobText("schema_version: 2\nsessions: []\n"),
       "run job.yaml",
       2,
       {"job.yaml:1", "schema_version", "not supported"}},
      {"session folder missing",
       "tum",
       JobText("schema_version: 1\njob: {workspace: ws}\nsessions:\n  - {name: s, source: tum, path: nowhere}\n"),
       "run job.yaml",
       3,
       {"job.yaml:4", "sessions.s.path", "does not exist"}},
      {"unknown source",
       "tum",
       JobText("schema_version: 1\njob: {workspace: ws}\nsessions:\n  - {name: s, source: tumm, path: data}\n"),
       "run job.yaml",
       2,
       {"job.yaml:4", "did you mean 'tum'"}},
      {"negative depth_scale",
       "tum",
       JobText(Job(cam + "    depth_scale: -5\n")),
       "run job.yaml",
       2,
       {"job.yaml:8", "sessions.s.depth_scale"}},
      {"frames.last before first",
       "tum",
       JobText(Job(cam + "    frames: {first: 5, last: 2}\n")),
       "run job.yaml",
       2,
       {"sessions.s.frames.last", "before first"}},
      {"escaping session name",
       "tum",
       JobText("schema_version: 1\njob: {workspace: ws}\nsessions:\n  - {name: ../x, source: tum, path: data}\n"),
       "run job.yaml",
       2,
       {"job.yaml:4", "not a plain folder name"}},
      {"duplicate session name",
       "tum",
       JobText(Job(cam) + "  - {name: s, source: tum, path: data}\n"),
       "run job.yaml",
       2,
       {"duplicate session name 's'"}},
      {"a folder given as the job", "tum", Noop(), "run data", 2, {"data: is a folder, not a job file"}},
      {"job file missing", "tum", Noop(), "run nojob.yaml", 2, {"nojob.yaml: job file not found"}},
      {"--only unknown stage", "tum", Noop(), "run job.yaml --only extract", 2, {"--only", "unknown stage 'extract'"}},
      {"--from after --until",
       "tum",
       Noop(),
       "run job.yaml --from align_pairs --until extract_frames",
       2,
       {"--from", "comes after"}},
      {"--session unknown",
       "tum",
       Noop(),
       "run job.yaml --session other",
       2,
       {"--session", "no session named 'other'"}},
  };
  RunAll(cases);
}

// ---- the session's list files: exit 3, the file and its line ----
TEST_F(BadInputMatrix, ListFiles) {
  if (tum_.empty()) GTEST_SKIP() << "SKIPPED: ../shared/data/tum_fr1_desk_9frames not found";
  // rgb.txt / depth.txt are read when there is no associations.txt.
  auto lists = [](std::function<void(const std::string&)> f) {
    return [f](const std::string& root) {
      fs::remove(root + "/data/associations.txt");
      f(root + "/data/");
    };
  };
  auto assoc = [](std::function<void(const std::string&)> f) {
    return [f](const std::string& root) { f(root + "/data/associations.txt"); };
  };
  auto duplicate = [](const std::string& file, int n) {
    const std::string l = DataLine(file, n), next = DataLine(file, n + 1);
    ReplaceLine(file, next, l);
  };
  auto swap_stamp = [](const std::string& file, int n, const std::string& t) {
    const std::string l = DataLine(file, n);
    ReplaceLine(file, l, t + l.substr(l.find(' ')));
  };
  std::vector<Case> cases = {
      {"rgb.txt decreasing",
       "tum",
       lists([&](const std::string& d) { swap_stamp(d + "rgb.txt", 3, "1305031453.0"); }),
       "run job.yaml --until extract_frames",
       3,
       {"rgb.txt", "line 8", "before the one above"}},
      {"rgb.txt duplicate",
       "tum",
       lists([&](const std::string& d) { duplicate(d + "rgb.txt", 2); }),
       "run job.yaml --until extract_frames",
       3,
       {"rgb.txt", "line 8", "duplicate"}},
      {"rgb.txt negative",
       "tum",
       lists([&](const std::string& d) { swap_stamp(d + "rgb.txt", 0, "-1.5"); }),
       "run job.yaml --until extract_frames",
       3,
       {"rgb.txt", "line 5", "negative"}},
      {"rgb.txt malformed line",
       "tum",
       lists([&](const std::string& d) { ReplaceLine(d + "rgb.txt", DataLine(d + "rgb.txt", 1), "abc"); }),
       "run job.yaml --until extract_frames",
       3,
       {"rgb.txt", "line 6", "expected 'timestamp path'"}},
      {"depth.txt decreasing",
       "tum",
       lists([&](const std::string& d) { swap_stamp(d + "depth.txt", 4, "1305031453.0"); }),
       "run job.yaml --until extract_frames",
       3,
       {"depth.txt", "line 9", "before the one above"}},
      {"depth.txt duplicate",
       "tum",
       lists([&](const std::string& d) { duplicate(d + "depth.txt", 0); }),
       "run job.yaml --until extract_frames",
       3,
       {"depth.txt", "line 6", "duplicate"}},
      {"rgb.txt is a folder",
       "tum",
       lists([](const std::string& d) {
         fs::remove(d + "rgb.txt");
         fs::create_directory(d + "rgb.txt");
       }),
       "run job.yaml --until extract_frames",
       3,
       {"rgb.txt", "folder"}},
      {"no rgb.txt and no associations.txt",
       "tum",
       lists([](const std::string& d) { fs::remove(d + "rgb.txt"); }),
       "run job.yaml --until extract_frames",
       3,
       {"rgb.txt", "missing"}},
      {"associations.txt negative",
       "tum",
       assoc([&](const std::string& f) {
         const std::string l = DataLine(f, 0);
         ReplaceLine(f, l, "-0.01 " + Field(l, 1) + " 0.0 " + Field(l, 3));
       }),
       "run job.yaml --until extract_frames",
       3,
       {"associations.txt", "line 1", "negative"}},
      {"associations.txt duplicate",
       "tum",
       assoc([&](const std::string& f) { duplicate(f, 3); }),
       "run job.yaml --until extract_frames",
       3,
       {"associations.txt", "line 5", "duplicate"}},
      {"associations.txt decreasing",
       "tum",
       assoc([&](const std::string& f) {
         const std::string a = DataLine(f, 2), b = DataLine(f, 3);
         ReplaceLine(f, a, "@@");
         ReplaceLine(f, b, a);
         ReplaceLine(f, "@@", b);
       }),
       "run job.yaml --until extract_frames",
       3,
       {"associations.txt", "line 4", "before the one above"}},
      {"associations.txt 45 ms apart",
       "tum",
       assoc([&](const std::string& f) {
         const std::string l = DataLine(f, 1);
         const double t = std::stod(Field(l, 0)) + 0.045;
         std::ostringstream ss;
         ss.precision(17);
         ss << Field(l, 0) << " " << Field(l, 1) << " " << t << " " << Field(l, 3);
         ReplaceLine(f, l, ss.str());
       }),
       "run job.yaml --until extract_frames",
       3,
       {"associations.txt", "line 2", "45 ms apart", "tolerance"}},
      {"associations.txt malformed",
       "tum",
       assoc([&](const std::string& f) { ReplaceLine(f, DataLine(f, 4), "1 a"); }),
       "run job.yaml --until extract_frames",
       3,
       {"associations.txt", "line 5", "expected"}},
      {"associations.txt not a number",
       "tum",
       assoc([&](const std::string& f) {
         const std::string l = DataLine(f, 4);
         ReplaceLine(f, l, "nan " + l.substr(l.find(' ') + 1));
       }),
       "run job.yaml --until extract_frames",
       3,
       {"associations.txt", "line 5"}},
      {"groundtruth decreasing",
       "tum",
       [&](const std::string& root) { swap_stamp(root + "/data/groundtruth.txt", 5, "1305031400.0"); },
       "run job.yaml --until extract_frames",
       3,
       {"groundtruth.txt", "before the one above"}},
      {"groundtruth duplicate",
       "tum",
       [&](const std::string& root) { duplicate(root + "/data/groundtruth.txt", 5); },
       "run job.yaml --until extract_frames",
       3,
       {"groundtruth.txt", "duplicate"}},
      {"groundtruth not a number",
       "tum",
       [&](const std::string& root) {
         const std::string f = root + "/data/groundtruth.txt", l = DataLine(f, 2);
         ReplaceLine(f, l, Field(l, 0) + " 1 2 x 0 0 0 1");
       },
       "run job.yaml --until extract_frames",
       3,
       {"groundtruth.txt", "line 6", "not a number"}},
      {"groundtruth 7 values",
       "tum",
       [&](const std::string& root) {
         const std::string f = root + "/data/groundtruth.txt", l = DataLine(f, 2);
         ReplaceLine(f, l, Field(l, 0) + " 1 2 3 0 0 1");
       },
       "run job.yaml --until extract_frames",
       3,
       {"groundtruth.txt", "line 6", "expected 8"}},
      {"groundtruth zero quaternion",
       "tum",
       [&](const std::string& root) {
         const std::string f = root + "/data/groundtruth.txt", l = DataLine(f, 2);
         ReplaceLine(f, l, Field(l, 0) + " 1 2 3 0 0 0 0");
       },
       "run job.yaml --until extract_frames",
       3,
       {"groundtruth.txt", "line 6", "zero norm"}},
      {"intrinsics.txt malformed",
       "tum",
       [](const std::string& root) {
         WriteText(root + "/data/intrinsics.txt", "525 525 abc\n");
         WriteText(root + "/job.yaml", Job());
       },
       "run job.yaml --until extract_frames",
       3,
       {"intrinsics.txt", "expected"}},
  };
  RunAll(cases);
}

// ---- images: each bad frame named with its reason; above max_failed_fraction the stage fails ----
TEST_F(BadInputMatrix, Images) {
  if (tum_.empty() || open3d_.empty())
    GTEST_SKIP() << "SKIPPED: ../shared/data/tum_fr1_desk_9frames or open3d not found";
  auto colour = [](std::function<void(const std::string&)> f) {
    return [f](const std::string& root) {
      Own(root + "/data/rgb");
      f(FirstFile(root + "/data/rgb", ".png"));
    };
  };
  auto depth = [](std::function<void(const std::string&)> f) {
    return [f](const std::string& root) {
      Own(root + "/data/depth");
      f(FirstFile(root + "/data/depth", ".png"));
    };
  };
  auto jpeg = [](std::function<void(const std::string&)> f) {
    return [f](const std::string& root) {
      Own(root + "/data/color");
      f(FirstFile(root + "/data/color", ".jpg"));
    };
  };
  // One bad frame of 9 (or 5) is more than the default max_failed_fraction 0.1: exit 3 (bad input).
  std::vector<Case> cases = {
      {"truncated colour PNG",
       "tum",
       colour([](const std::string& f) { Truncate(f, 0.6); }),
       "run job.yaml --until extract_frames",
       3,
       {"rgb/", "corrupt_color", "truncated"},
       "",
       "10_frames"},
      {"colour PNG claiming 60000x60000",
       "tum",
       colour([](const std::string& f) { ClaimPngSize(f, 60000, 60000); }),
       "run job.yaml --until extract_frames",
       3,
       {"rgb/", "60000x60000", "limit"},
       "",
       "10_frames"},
      {"colour PNG claiming 6000x6000 (under the limit)",
       "tum",
       colour([](const std::string& f) { ClaimPngSize(f, 6000, 6000); }),
       "run job.yaml --until extract_frames",
       3,
       {"rgb/", "image data of the wrong size"},
       "",
       "10_frames"},
      {"empty colour file",
       "tum",
       colour([](const std::string& f) { WriteText(f, ""); }),
       "run job.yaml --until extract_frames",
       3,
       {"rgb/", "empty colour image"},
       "",
       "10_frames"},
      {"colour file of text",
       "tum",
       colour([](const std::string& f) { WriteText(f, "not an image\n"); }),
       "run job.yaml --until extract_frames",
       3,
       {"rgb/", "cannot decode colour image"},
       "",
       "10_frames"},
      {"colour PNG with a flipped byte",
       "tum",
       colour([](const std::string& f) {
         std::string s = ReadText(f);
         s[s.size() / 2] = static_cast<char>(s[s.size() / 2] ^ 0x5a);
         WriteText(f, s);
       }),
       "run job.yaml --until extract_frames",
       3,
       {"rgb/", "CRC mismatch"},
       "",
       "10_frames"},
      {"colour image missing",
       "tum",
       colour([](const std::string& f) { fs::remove(f); }),
       "run job.yaml --until extract_frames",
       3,
       {"rgb/", "missing"},
       "",
       "10_frames"},
      {"colour path is a folder",
       "tum",
       colour([](const std::string& f) {
         fs::remove(f);
         fs::create_directory(f);
       }),
       "run job.yaml --until extract_frames",
       3,
       {"rgb/", "is a folder"},
       "",
       "10_frames"},
      {"truncated depth PNG",
       "tum",
       depth([](const std::string& f) { Truncate(f, 0.5); }),
       "run job.yaml --until extract_frames",
       3,
       {"depth/", "truncated"},
       "",
       "10_frames"},
      {"depth PNG claiming 60000x60000",
       "tum",
       depth([](const std::string& f) { ClaimPngSize(f, 60000, 60000); }),
       "run job.yaml --until extract_frames",
       3,
       {"depth/", "60000x60000"},
       "",
       "10_frames"},
      {"depth image missing",
       "tum",
       depth([](const std::string& f) { fs::remove(f); }),
       "run job.yaml --until extract_frames",
       3,
       {"depth/", "missing"},
       "",
       "10_frames"},
      {"depth image 8-bit colour",
       "tum",
       [](const std::string& root) {
         Own(root + "/data/depth");
         fs::copy_file(FirstFile(root + "/data/rgb", ".png"), FirstFile(root + "/data/depth", ".png"),
                       fs::copy_options::overwrite_existing);
       },
       "run job.yaml --until extract_frames",
       3,
       {"depth/", "not 16-bit"},
       "",
       "10_frames"},
      {"truncated JPEG (Open3D)",
       "open3d",
       jpeg([](const std::string& f) { Truncate(f, 0.5); }),
       "run job.yaml --until extract_frames",
       3,
       {"color/", "Premature end of JPEG"},
       "",
       "10_frames"},
      {"JPEG cut just before its end marker",
       "open3d",
       jpeg([](const std::string& f) {
         const std::string s = ReadText(f);
         WriteText(f, s.substr(0, s.size() - 2));
       }),
       "run job.yaml --until extract_frames",
       3,
       {"color/", "JPEG"},
       "",
       "10_frames"},
      {"JPEG claiming 65000x65000",
       "open3d",
       jpeg([](const std::string& f) { ClaimJpegSize(f, 65000, 65000); }),
       "run job.yaml --until extract_frames",
       3,
       {"color/", "65000x65000", "limit"},
       "",
       "10_frames"},
      {"rgbd.match duplicate line",
       "open3d",
       [](const std::string& root) {
         const std::string f = root + "/data/rgbd.match";
         ReplaceLine(f, DataLine(f, 2), DataLine(f, 1));
       },
       "run job.yaml --until extract_frames",
       3,
       {"rgbd.match", "line 3", "listed twice"}},
      {"rgbd.match names a missing file",
       "open3d",
       [](const std::string& root) {
         const std::string f = root + "/data/rgbd.match";
         ReplaceLine(f, DataLine(f, 4), "depth/00009.png color/00004.jpg");
       },
       "run job.yaml --until extract_frames",
       3,
       {"rgbd.match", "line 5", "depth/00009.png does not exist"}},
      {"rgbd.match malformed",
       "open3d",
       [](const std::string& root) {
         const std::string f = root + "/data/rgbd.match";
         ReplaceLine(f, DataLine(f, 0), "depth/00000.png");
       },
       "run job.yaml --until extract_frames",
       3,
       {"rgbd.match", "line 1", "expected 'depth_path color_path'"}},
      {"Open3D colour/depth count mismatch",
       "open3d",
       [](const std::string& root) {
         Own(root + "/data/depth");
         fs::remove(FirstFile(root + "/data/depth", ".png"));
       },
       "run job.yaml --until extract_frames",
       3,
       {"color/ has 5 images but depth/ has 4"}},
  };
  RunAll(cases);
}

// ---- artifacts damaged after a good run: the stage reading them names the file and removes the
// producing stage's manifest, so a plain run recomputes it (instead of failing forever) ----
TEST_F(BadInputMatrix, DamagedArtifacts) {
  if (tum_.empty()) GTEST_SKIP() << "SKIPPED: ../shared/data/tum_fr1_desk_9frames not found";
  auto first = [](const std::string& root, const std::string& folder, const std::string& ext) {
    return FirstFile(root + "/ws/s/" + folder, ext);
  };
  auto flip = [](const std::string& f) {
    std::string s = ReadText(f);
    s[s.size() - 10] = static_cast<char>(s[s.size() - 10] ^ 1);
    WriteText(f, s);
  };
  const std::string recompute = "recomputes it";
  std::vector<Case> cases = {
      {"truncated .feat",
       "tum",
       [&](const std::string& root) { Truncate(first(root, "20_features", ".feat"), 0.5); },
       "run job.yaml --only filter_correspondences --force",
       3,
       {"20_features/", ".feat", recompute},
       "cache_features",
       "20_features",
       "run job.yaml --until filter_correspondences"},
      {"flipped byte in .feat",
       "tum",
       [&](const std::string& root) { flip(first(root, "20_features", ".feat")); },
       "run job.yaml --only filter_correspondences --force",
       3,
       {".feat", "differs", recompute},
       "cache_features",
       "20_features",
       "run job.yaml --until filter_correspondences"},
      {"truncated frames.idx",
       "tum",
       [&](const std::string& root) { Truncate(root + "/ws/s/10_frames/frames.idx", 0.5); },
       "run job.yaml --only cache_features --force",
       3,
       {"frames.idx", recompute},
       "extract_frames",
       "10_frames",
       "run job.yaml --until cache_features"},
      {"damaged extracted colour frame",
       "tum",
       [&](const std::string& root) { flip(first(root, "10_frames/color", ".png")); },
       "run job.yaml --only cache_features --force",
       3,
       {"10_frames/color/", recompute},
       "extract_frames",
       "10_frames",
       "run job.yaml --until cache_features"},
      {"truncated .corr",
       "tum",
       [&](const std::string& root) { Truncate(first(root, "30_correspondences", ".corr"), 0.3); },
       "run job.yaml --only align_pairs --force",
       3,
       {"30_correspondences/", ".corr", recompute},
       "filter_correspondences",
       "30_correspondences",
       "run job.yaml --until align_pairs"},
      {"truncated edges.bin",
       "tum",
       [&](const std::string& root) { Truncate(root + "/ws/s/40_pairwise/edges.bin", 0.5); },
       "run job.yaml --only refine_bundle --force",
       3,
       {"40_pairwise/edges.bin", recompute},
       "align_pairs",
       "40_pairwise",
       "run job.yaml --until align_pairs"},
      {"a listed output deleted",
       "tum",
       [&](const std::string& root) { fs::remove(first(root, "20_features", ".feat")); },
       "run job.yaml --only filter_correspondences --force",
       3,
       {".feat", "missing", recompute},
       "cache_features",
       "20_features",
       "run job.yaml --until filter_correspondences"},
      // The issue's "old manifest copied over outputs made with other options": the outputs no
      // longer hash to what the manifest lists, so the stage reading them refuses them and the
      // producer recomputes.
      {"an old manifest over outputs made with other options",
       "tum",
       [&](const std::string& root) {
         const std::string m = root + "/ws/s/20_features/manifest.yaml", old = ReadText(m);
         std::string log;
         ASSERT_EQ(RunCommandIn(root,
                                "run job.yaml --only cache_features --force --quiet --set "
                                "stages.cache_features.depth_window_px=0",
                                &log),
                   0)
             << log;
         ASSERT_NE(ReadText(m), old) << "the other options must give other features";
         WriteText(m, old);
       },
       "run job.yaml --only filter_correspondences --force",
       3,
       {"20_features/", ".feat", "differs", recompute},
       "cache_features",
       "20_features",
       "run job.yaml --until filter_correspondences"},
      {"recon verify names a damaged file",
       "tum",
       [&](const std::string& root) { flip(first(root, "20_features", ".feat")); },
       "verify job.yaml",
       3,
       {"20_features/", ".feat", "differs", "DAMAGED"},
       "cache_features",
       "30_correspondences"},
  };
  RunAll(cases);
}

// ---- the workspace lock, temporary files, signals ----
TEST_F(BadInputMatrix, LockAndTempFiles) {
  if (tum_.empty()) GTEST_SKIP() << "SKIPPED: ../shared/data/tum_fr1_desk_9frames not found";
  TempDir dir;
  fs::copy(tum_, dir / "data", fs::copy_options::recursive);
  WriteText(dir / "job.yaml", Job(kTumCamera));
  std::string out;
  auto recon = [&](const std::string& args) {
    return testing::RunCommand("cd '" + dir.path() + "' && { " + testing::BinPath("recon") + " " + args + "; }", &out);
  };
  {
    const WorkspaceLock held(dir / "ws/s", false);  // another run, as far as recon can tell
    EXPECT_EQ(recon("run job.yaml --until extract_frames --quiet"), 1) << out;
    EXPECT_NE(out.find(".recon.lock"), std::string::npos) << out;
    EXPECT_NE(out.find("pid " + std::to_string(::getpid())), std::string::npos) << out;
    EXPECT_FALSE(FileExists(dir / "ws/s/10_frames/manifest.yaml"));
    EXPECT_EQ(recon("status job.yaml"), 0) << out;
    EXPECT_NE(out.find("a run is in progress (pid " + std::to_string(::getpid()) + ")"), std::string::npos) << out;
  }
  EXPECT_EQ(recon("status job.yaml"), 0) << out;
  EXPECT_EQ(out.find("in progress"), std::string::npos) << out;
  // Two runs at once: the second fails at once naming the first; the first completes. The second
  // starts once the first holds the lock (a fixed delay raced the first run's start-up).
  std::string first_out;
  int first_rc = -1;
  std::thread first([&] {
    first_rc = testing::RunCommand(
        "cd '" + dir.path() + "' && " + testing::BinPath("recon") + " run job.yaml --until cache_features --quiet",
        &first_out);
  });
  std::optional<long> holder;
  for (int i = 0; i < 3000 && !holder; ++i) {
    holder = WorkspaceLock::Holder(dir / "ws/s");
    if (!holder) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  const bool held = holder.has_value() && *holder > 0;  // kill(0, ...) would stop this whole process group
  // The first run is stopped while the second tries, so that it cannot finish first.
  if (held) ::kill(static_cast<pid_t>(*holder), SIGSTOP);
  const int second_rc = held ? recon("run job.yaml --until extract_frames --quiet") : -1;
  if (held) ::kill(static_cast<pid_t>(*holder), SIGCONT);
  first.join();
  ASSERT_TRUE(held) << "the first run never held the lock: " << first_out;
  EXPECT_EQ(second_rc, 1) << out;
  EXPECT_NE(out.find("another recon run (pid "), std::string::npos) << out;
  EXPECT_EQ(first_rc, 0) << first_out;
  EXPECT_TRUE(FileExists(dir / "ws/s/10_frames/manifest.yaml"));
  // Temporary files of a killed writer are removed by the next run of the stage (even up to date).
  ASSERT_EQ(recon("run job.yaml --until cache_features --quiet"), 0) << out;
  WriteText(dir / "ws/s/10_frames/color/000003.png.tmp.4242.7", "partial");
  WriteText(dir / "ws/s/20_features/000001.feat.tmp.4242.8", "partial");
  WriteText(dir / "ws/s/job.resolved.yaml.tmp.4242.9", "partial");
  ASSERT_EQ(recon("run job.yaml --until cache_features --quiet"), 0) << out;
  EXPECT_NE(out.find("up to date"), std::string::npos) << out;
  EXPECT_EQ(recon("verify job.yaml"), 0) << out;
  EXPECT_NE(out.find("cache_features           ok"), std::string::npos) << out;
  for (const auto& e : fs::recursive_directory_iterator(dir / "ws"))
    EXPECT_FALSE(IsTempFileName(e.path().filename().string())) << e.path();
}

// Permission denied is named as such, not as a missing file (root reads any file: skipped there).
TEST_F(BadInputMatrix, UnreadableFileIsNamedAsSuch) {
  if (tum_.empty()) GTEST_SKIP() << "SKIPPED: ../shared/data/tum_fr1_desk_9frames not found";
  if (::geteuid() == 0) GTEST_SKIP() << "running as root: permissions do not stop reads";
  TempDir dir;
  LinkCopy(tum_, dir / "data");
  WriteText(dir / "job.yaml", Job(kTumCamera));
  fs::permissions(dir / "data/associations.txt", fs::perms::none);  // the list the TUM reader takes first
  std::string out;
  EXPECT_EQ(RunCommandIn(dir.path(), "run job.yaml --until extract_frames --quiet", &out), 3) << out;
  EXPECT_NE(out.find("associations.txt"), std::string::npos) << out;
  EXPECT_NE(out.find("Permission denied"), std::string::npos) << out;
  EXPECT_EQ(out.find("missing"), std::string::npos) << out;
  fs::permissions(dir / "data/associations.txt", fs::perms::owner_read | fs::perms::owner_write);
}

TEST_F(BadInputMatrix, SigtermStopsAtAnItemBoundary) {
  if (tum_.empty()) GTEST_SKIP() << "SKIPPED: ../shared/data/tum_fr1_desk_9frames not found";
  TempDir dir;
  fs::copy(tum_, dir / "data", fs::copy_options::recursive);
  WriteText(dir / "job.yaml", Job(kTumCamera));
  std::string out;
  for (const char* sig : {"TERM", "INT"}) {
    // The signal arrives while extract_frames works (it takes about a second on 9 frames).
    const int rc = testing::RunCommand("cd '" + dir.path() + "' && rm -rf ws && (" + testing::BinPath("recon") +
                                           " run job.yaml --force --until extract_frames --threads 1 & p=$!; "
                                           "for i in $(seq 400); do [ -d ws/s/10_frames/color ] && break; sleep 0.02; "
                                           "done; kill -" +
                                           sig + " $p; wait $p)",
                                       &out);
    EXPECT_EQ(rc, std::string(sig) == "TERM" ? 143 : 130) << out;
    EXPECT_NE(out.find("interrupted by SIG"), std::string::npos) << out;
    EXPECT_FALSE(FileExists(dir / "ws/s/10_frames/manifest.yaml"));
    for (const auto& e : fs::recursive_directory_iterator(dir / "ws"))
      EXPECT_FALSE(IsTempFileName(e.path().filename().string())) << e.path();
  }
  EXPECT_EQ(testing::RunCommand("cd '" + dir.path() + "' && " + testing::BinPath("recon") +
                                    " run job.yaml --until extract_frames --quiet",
                                &out),
            0)
      << out;
  EXPECT_TRUE(FileExists(dir / "ws/s/10_frames/manifest.yaml"));
}

}  // namespace
}  // namespace recon
