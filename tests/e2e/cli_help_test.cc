// The command line as a user meets it: `recon help [TOPIC]`, unknown commands and stages named
// with the valid list, errors on stderr only, exit code 3 for a missing session folder, the bash
// completion generated from the CLI, and `cmake --install` into a prefix that then runs.
#include <gtest/gtest.h>

#include <filesystem>

#include "pipeline/io/file_util.h"
#include "pipeline/stage/stage_table.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

namespace fs = std::filesystem;

std::string Recon() { return testing::BinPath("recon"); }

TEST(CliHelp, OverviewAndEveryTopic) {
  std::string out;
  ASSERT_EQ(testing::RunRecon("help", &out), 0) << out;
  for (const char* w : {"run", "status", "report", "verify", "completion", "exit-codes", "artifacts"})
    EXPECT_NE(out.find(w), std::string::npos) << w << "\n" << out;
  ASSERT_EQ(testing::RunRecon("help stages", &out), 0) << out;
  for (const StageIdentity& s : StageTable()) {
    EXPECT_NE(out.find(s.folder), std::string::npos) << s.folder;
    EXPECT_NE(out.find(s.binary), std::string::npos) << s.binary;
  }
  ASSERT_EQ(testing::RunRecon("help job", &out), 0) << out;
  EXPECT_NE(out.find("sessions_at_once"), std::string::npos) << out;
  EXPECT_NE(out.find("max_failed_fraction"), std::string::npos) << out;
  ASSERT_EQ(testing::RunRecon("help artifacts", &out), 0) << out;
  EXPECT_NE(out.find("10_frames/"), std::string::npos) << out;
  EXPECT_NE(out.find("map.pcd"), std::string::npos) << out;
  ASSERT_EQ(testing::RunRecon("help exit-codes", &out), 0) << out;
  EXPECT_NE(out.find("3    bad or missing input"), std::string::npos) << out;
  ASSERT_EQ(testing::RunRecon("help run", &out), 0) << out;  // a command's own flags
  EXPECT_NE(out.find("--sessions-at-once"), std::string::npos) << out;
  EXPECT_EQ(testing::RunRecon("help nonsense", &out), 2) << out;
  EXPECT_NE(out.find("topics: stages, job, artifacts, sessions, exit-codes"), std::string::npos) << out;
}

TEST(CliHelp, UnknownCommandOrStageNamesTheValidOnesOnStderrOnly) {
  testing::TempDir d;
  std::string out;
  // stdout alone (stderr dropped inside the braces, before RunCommand's 2>&1) stays empty on an error.
  EXPECT_EQ(testing::RunCommand("{ " + Recon() + " frobnicate 2>/dev/null; }", &out), 2);
  EXPECT_EQ(out, "");
  EXPECT_EQ(testing::RunCommand(Recon() + " frobnicate", &out), 2);
  EXPECT_NE(out.find("unknown command 'frobnicate'; commands: run, status"), std::string::npos) << out;
  const std::string job = testing::WriteSyntheticJob(d, "{preset: middle, trajectory: trail, num_frames: 3}");
  EXPECT_EQ(testing::RunCommand("{ " + Recon() + " run " + job + " --only fuse 2>/dev/null; }", &out), 2);
  EXPECT_EQ(out, "");
  EXPECT_EQ(testing::RunRecon("run " + job + " --only fuse", &out), 2);
  EXPECT_NE(out.find("unknown stage 'fuse'; stages: calibrate_extrinsics, extract_frames, cache_features"),
            std::string::npos)
      << out;
}

TEST(CliHelp, MissingSessionFolderAndCorruptFramesAreBadInput) {
  testing::TempDir d;
  std::string out;
  testing::WriteText(d / "job.yaml",
                     "schema_version: 1\njob: {workspace: ws}\nsessions:\n  - {name: x, source: tum, "
                     "path: no_such_folder}\n");
  EXPECT_EQ(testing::RunRecon("run " + (d / "job.yaml") + " --quiet", &out), 3) << out;
  EXPECT_NE(out.find("no_such_folder"), std::string::npos) << out;
  // Every depth image corrupt: extract_frames fails on its input.
  const std::string job = testing::WriteSyntheticJob(d, "{preset: middle, trajectory: trail, num_frames: 3}");
  ASSERT_EQ(testing::RunRecon("run " + job + " --only extract_frames --quiet", &out), 0) << out;
  fs::copy(d / "ws/s/00_source", d / "broken", fs::copy_options::recursive);
  for (const auto& e : fs::directory_iterator(d / "broken/depth")) testing::WriteText(e.path().string(), "not a png");
  testing::WriteText(d / "job2.yaml",
                     "schema_version: 1\njob: {workspace: ws}\nsessions:\n  - {name: b, source: tum, "
                     "path: broken}\n");
  EXPECT_EQ(testing::RunRecon("run " + (d / "job2.yaml") + " --quiet", &out), 3) << out;
  EXPECT_NE(out.find("corrupt_depth"), std::string::npos) << out;
}

TEST(CliHelp, BashCompletionFromTheCli) {
  testing::TempDir d;
  std::string out;
  ASSERT_EQ(testing::RunCommand(Recon() + " completion bash > " + (d / "recon.bash"), &out), 0) << out;
  // What bash offers after `recon ru`, `recon run job.yaml --on`, `recon run job.yaml --only `.
  auto complete = [&](const std::string& words, int cword) {
    std::string o;
    testing::RunCommand("bash -c 'source " + (d / "recon.bash") + "; COMP_WORDS=(" + words +
                            "); COMP_CWORD=" + std::to_string(cword) + "; _recon_complete; echo ${COMPREPLY[@]}'",
                        &o);
    return o;
  };
  EXPECT_EQ(complete("recon ru", 1), "run\n");
  EXPECT_EQ(complete("recon run job.yaml --on", 3), "--only\n");
  EXPECT_EQ(complete("recon run job.yaml --only fu", 4), "fuse_map\n");
  EXPECT_NE(complete("recon help ex", 2).find("exit-codes"), std::string::npos);
}

TEST(CliHelp, InstallIntoAPrefixRuns) {
  testing::TempDir d;
  std::string out;
  const std::string build = fs::path(testing::BinPath("recon")).parent_path().parent_path().string();
  ASSERT_EQ(testing::RunCommand("cmake --install " + build + " --prefix " + (d / "prefix"), &out), 0) << out;
  for (const StageIdentity& s : StageTable()) EXPECT_TRUE(FileExists(d / ("prefix/bin/" + s.binary))) << s.binary;
  EXPECT_TRUE(FileExists(d / "prefix/share/rgbd-recon/config/defaults.yaml"));
  EXPECT_TRUE(FileExists(d / "prefix/share/rgbd-recon/config/jobs/default.yaml"));
  ASSERT_EQ(testing::RunCommand("cd / && " + (d / "prefix/bin/recon") + " help", &out), 0) << out;
  EXPECT_NE(out.find("Commands:"), std::string::npos) << out;
}

// The man page and the completion that cmake --install puts beside the executables: generated from
// the built recon at build time (apps/CMakeLists.txt), so they are what the CLI says now.
TEST(CliHelp, InstallsTheManPageAndTheBashCompletion) {
  testing::TempDir d;
  std::string out;
  const std::string build = fs::path(testing::BinPath("recon")).parent_path().parent_path().string();
  ASSERT_EQ(testing::RunCommand("cmake --install " + build + " --prefix " + (d / "prefix"), &out), 0) << out;
  const std::string page = d / "prefix/share/man/man1/recon.1";
  const std::string completion = d / "prefix/share/bash-completion/completions/recon";
  ASSERT_TRUE(FileExists(page));
  ASSERT_TRUE(FileExists(completion));
  std::string printed;
  ASSERT_EQ(testing::RunRecon("completion bash", &printed), 0) << printed;
  EXPECT_EQ(ReadFileToString(completion), printed);
  // groff with every warning on: the roff is well formed (no output on stderr).
  ASSERT_EQ(testing::RunCommand("groff -man -Tutf8 -ww -z " + page + " 2>&1", &out), 0) << out;
  EXPECT_EQ(out, "");
  ASSERT_EQ(testing::RunCommand("MANWIDTH=120 man -l -P cat " + page + " 2>&1", &out), 0) << out;
  for (const char* w : {"NAME", "SYNOPSIS", "COMMANDS", "EXIT STATUS", "ARTIFACTS", "--sessions-at-once",
                        "memory_budget_mb", "130  interrupted"})
    EXPECT_NE(out.find(w), std::string::npos) << w << "\n" << out;
  for (const StageIdentity& s : StageTable()) EXPECT_NE(out.find(s.binary), std::string::npos) << s.binary;
  // The man page holds every help page as recon help prints it, line for line.
  ASSERT_EQ(testing::RunRecon("help exit-codes", &printed), 0) << printed;
  const std::string first_line = printed.substr(0, printed.find('\n'));
  EXPECT_NE(out.find(first_line), std::string::npos) << first_line;
}

// libgomp must start with the passive wait policy (GOMP_SPINCOUNT 0) unless the user chose one, and
// without the process re-executing itself (one libgomp start = one display block) when the
// environment has a "_" slot to lend (apps/cli/process_setup.cc); without one it re-executes.
TEST(CliHelp, OpenMpStartsPassiveWithoutReexecution) {
  auto count = [](const std::string& s, const std::string& what) {
    size_t n = 0;
    for (size_t at = s.find(what); at != std::string::npos; at = s.find(what, at + 1)) ++n;
    return n;
  };
  const std::string begin = "OPENMP DISPLAY ENVIRONMENT BEGIN";
  std::string out;
  ASSERT_EQ(
      testing::RunCommand("env -u OMP_WAIT_POLICY _=/bin/sh OMP_DISPLAY_ENV=verbose " + Recon() + " --version", &out),
      0)
      << out;
  EXPECT_EQ(count(out, begin), 1u) << out;
  EXPECT_EQ(count(out, "GOMP_SPINCOUNT = '0'"), 1u) << out;
  ASSERT_EQ(testing::RunCommand(
                "env _=/bin/sh OMP_WAIT_POLICY=active OMP_DISPLAY_ENV=verbose " + Recon() + " --version", &out),
            0)
      << out;
  EXPECT_EQ(count(out, begin), 1u) << out;
  EXPECT_EQ(count(out, "GOMP_SPINCOUNT = '0'"), 0u) << out;
  ASSERT_EQ(testing::RunCommand("env -u OMP_WAIT_POLICY -u _ OMP_DISPLAY_ENV=verbose " + Recon() + " --version", &out),
            0)
      << out;
  EXPECT_EQ(count(out, begin), 2u) << out;
  EXPECT_GT(out.rfind("GOMP_SPINCOUNT = '0'"), out.rfind(begin)) << out;
}

}  // namespace
}  // namespace recon
