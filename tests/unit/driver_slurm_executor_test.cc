// The Slurm executor without a cluster: the batch scripts it writes (golden files in
// tests/golden/slurm, paths replaced by @WORKSPACE@ / @BIN@ / @JOB@), which (stage, session) pairs
// it submits, the job.slurm keys, the node-local workspace refusal and the parsing of the
// scontrol / sacct lines `recon status` reads. Set RECON_UPDATE_GOLDEN=1 to rewrite the golden files.
#include <gtest/gtest.h>

#include <cstdlib>

#include "pipeline/core/error.h"
#include "pipeline/driver/job_runner.h"
#include "pipeline/driver/slurm_executor.h"
#include "pipeline/io/file_util.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

std::string Replace(std::string s, const std::string& from, const std::string& to) {
  for (size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size()))
    s.replace(at, from.size(), to);
  return s;
}

void ExpectGolden(const std::string& name, const std::string& text) {
  const std::string path = std::string(RECON_SOURCE_DIR) + "/tests/golden/slurm/" + name;
  if (const char* u = std::getenv("RECON_UPDATE_GOLDEN"); u && std::string(u) == "1") WriteFileAtomic(path, text);
  ASSERT_TRUE(FileExists(path)) << path << " (RECON_UPDATE_GOLDEN=1 writes it)";
  EXPECT_EQ(text, testing::ReadText(path)) << "golden " << path;
}

// Two synthetic sessions a and b; extra job keys go under job:.
std::string WriteTwoSessionJob(const testing::TempDir& d, const std::string& job_keys = "") {
  const std::string job = d / "job.yaml";
  testing::WriteText(job, "schema_version: 1\njob:\n  workspace: ws\n  threads: 3\n" + job_keys +
                              "sessions:\n"
                              "  - {name: a, source: synthetic, synthetic: {num_frames: 4}}\n"
                              "  - {name: b, source: synthetic, synthetic: {num_frames: 4}}\n");
  return job;
}

class SlurmScript : public ::testing::Test {
 protected:
  std::string Golden(const JobSpec& job, const StageArray& a, const SbatchInputs& in) {
    std::string s = SbatchScript(job, a, in);
    s = Replace(s, in.submission_dir, "@WORKSPACE@/slurm/@SUBMISSION@");
    s = Replace(s, in.job_file, "@JOB@");
    return Replace(s, in.bin_dir, "@BIN@");
  }
  SbatchInputs Inputs(const JobSpec& job) {
    SbatchInputs in;
    in.job_file = job.file;
    in.bin_dir = "/opt/recon/bin";
    in.submission_dir = JoinPath(SlurmDir(job), "20261218T000000Z-1");
    return in;
  }
};

TEST_F(SlurmScript, AllOptionsDependenciesOverridesAndForce) {
  testing::TempDir d;
  const JobSpec job = LoadCheckedJob(
      WriteTwoSessionJob(d, "  slurm: {partition: gpu, account: proj42, time: \"02:00:00\", qos: long}\n"), {});
  SbatchInputs in = Inputs(job);
  in.slurm = job.job.slurm;
  in.cpus_per_task = CpusPerTask(job, RunOptions{}, in.slurm);
  in.mem_mb = MemoryPerTaskMb(job, StageId::kAlignPairs, in.slurm);
  in.dependencies = {"101", "102"};
  in.overrides = {"stages.align_pairs.fit.max_iterations=7", "sessions.a.frames.last=2"};
  in.force = true;
  ExpectGolden("align_pairs_all_options.sbatch",
               Golden(job, {StageId::kAlignPairs, {0, 1}, ArrayKind::kWhole, {}}, in));
}

TEST_F(SlurmScript, DefaultsLeaveTheClusterDefaultsAndHaveNoDependency) {
  testing::TempDir d;
  const JobSpec job = LoadCheckedJob(WriteTwoSessionJob(d), {});
  SbatchInputs in = Inputs(job);
  in.cpus_per_task = CpusPerTask(job, RunOptions{}, job.job.slurm);
  in.mem_mb = MemoryPerTaskMb(job, StageId::kExtractFrames, job.job.slurm);
  const std::string s = Golden(job, {StageId::kExtractFrames, {1}, ArrayKind::kWhole, {}}, in);
  ExpectGolden("extract_frames_defaults.sbatch", s);
  for (const char* absent : {"--partition", "--account", "--time", "--qos", "--dependency", "--force", "--set"})
    EXPECT_EQ(s.find(absent), std::string::npos) << absent;
}

TEST_F(SlurmScript, ChunkArrayReadsSessionAndItemsAndWaitsForEveryEarlierTask) {
  testing::TempDir d;
  const JobSpec job = LoadCheckedJob(WriteTwoSessionJob(d, "  slurm: {items_per_task: 4}\n"), {});
  SbatchInputs in = Inputs(job);
  in.cpus_per_task = CpusPerTask(job, RunOptions{}, job.job.slurm);
  in.mem_mb = MemoryPerTaskMb(job, StageId::kCacheFeatures, job.job.slurm);
  in.after_all = {"101", "102"};
  in.overrides = {"stages.cache_features.max_failed_fraction=0.2"};
  in.force = true;  // chunks and merges compute what they are given: no --force
  const StageArray a{StageId::kCacheFeatures, {0, 1, 2}, ArrayKind::kChunks, {{0, {0, 3}}, {0, {4, 7}}, {1, {0, 3}}}};
  const std::string s = Golden(job, a, in);
  ExpectGolden("cache_features_chunks.sbatch", s);
  EXPECT_EQ(s.find("--force"), std::string::npos);
  EXPECT_EQ(ChunksText(job, a), "a 0:3\na 4:7\nb 0:3\n");
}

TEST_F(SlurmScript, MergeArrayPairsWithSessionsAndWaitsForItsChunks) {
  testing::TempDir d;
  const JobSpec job = LoadCheckedJob(WriteTwoSessionJob(d, "  slurm: {items_per_task: 4}\n"), {});
  SbatchInputs in = Inputs(job);
  in.cpus_per_task = CpusPerTask(job, RunOptions{}, job.job.slurm);
  in.mem_mb = MemoryPerTaskMb(job, StageId::kFilterCorrespondences, job.job.slurm);
  in.dependencies = {"101"};
  in.after_all = {"103"};
  ExpectGolden("filter_correspondences_merge.sbatch",
               Golden(job, {StageId::kFilterCorrespondences, {0, 1}, ArrayKind::kMerge, {}}, in));
}

// Session a has its frames extracted (4 frames: a bound), b has not (it stays one task).
TEST(SlurmPlan, ChunksWhereTheItemBoundIsKnownOneTaskPerSessionElsewhere) {
  testing::TempDir d;
  const JobSpec job = LoadCheckedJob(WriteTwoSessionJob(d), {});
  RunOptions o;
  o.quiet = true;
  o.sessions = {"a"};
  ASSERT_EQ(RunStages(job, o, StageId::kExtractFrames, StageId::kExtractFrames), kExitOk);
  o.sessions.clear();
  const StageArray whole{StageId::kCacheFeatures, {0, 1}, ArrayKind::kWhole, {}};
  std::vector<StageArray> split = SplitIntoChunks(job, o, whole, {}, 3);
  ASSERT_EQ(split.size(), 3u);
  EXPECT_EQ(split[0].kind, ArrayKind::kWhole);
  EXPECT_EQ(split[0].tasks, std::vector<int>{1});
  EXPECT_EQ(split[1].kind, ArrayKind::kChunks);
  EXPECT_EQ(split[1].tasks, (std::vector<int>{0, 1}));
  EXPECT_EQ(ChunksText(job, split[1]), "a 0:2\na 3:5\n") << "ceil(4 frames / 3), the last range clamped when run";
  EXPECT_EQ(split[2].kind, ArrayKind::kMerge);
  EXPECT_EQ(split[2].tasks, std::vector<int>{0});
  // 4 frames, consecutive pairs: 3 pairs, one chunk.
  split = SplitIntoChunks(job, o, {StageId::kFilterCorrespondences, {0}, ArrayKind::kWhole, {}}, {}, 3);
  ASSERT_EQ(split.size(), 2u);
  EXPECT_EQ(ChunksText(job, split[0]), "a 0:2\n");
  // Frames that are rerun in the same submission give no bound; items_per_task 0 is off.
  split = SplitIntoChunks(job, o, whole, {{StageId::kExtractFrames, {0}, ArrayKind::kWhole, {}}}, 3);
  ASSERT_EQ(split.size(), 1u);
  EXPECT_EQ(split[0].tasks, (std::vector<int>{0, 1}));
  EXPECT_EQ(SplitIntoChunks(job, o, whole, {}, 0).size(), 1u);
  EXPECT_EQ(SplitIntoChunks(job, o, {StageId::kAlignPairs, {0}, ArrayKind::kWhole, {}}, {}, 3).size(), 1u)
      << "a stage without item ranges";
}

TEST(SlurmOptions, CommandLineOverJobAndTheThreadAndMemoryBudgets) {
  testing::TempDir d;
  const JobSpec job =
      LoadCheckedJob(WriteTwoSessionJob(d, "  depth_cache_mb: 100\n  slurm: {partition: p1, qos: q1}\n"), {});
  SlurmOptions cli;
  cli.partition = "p2";
  const SlurmOptions m = MergeSlurmOptions(cli, job.job.slurm);
  EXPECT_EQ(m.partition, "p2");
  EXPECT_EQ(m.qos, "q1");
  RunOptions o;
  EXPECT_EQ(CpusPerTask(job, o, m), 3) << "job.threads";
  o.threads = 5;
  EXPECT_EQ(CpusPerTask(job, o, m), 5) << "--threads";
  o.threads = 0;
  EXPECT_EQ(CpusPerTask(job, o, m), 1) << "0 = all cores is unknown before a node is chosen";
  SlurmOptions fixed = m;
  fixed.cpus_per_task = 8;
  fixed.mem_mb = 3000;
  EXPECT_EQ(CpusPerTask(job, o, fixed), 8);
  EXPECT_EQ(MemoryPerTaskMb(job, StageId::kFuseMap, fixed), 3000);
  EXPECT_GT(MemoryPerTaskMb(job, StageId::kFuseMap, m), MemoryPerTaskMb(job, StageId::kExtractFrames, m));
  EXPECT_EQ(MemoryPerTaskMb(job, StageId::kExtractFrames, m) - 100,
            MemoryPerTaskMb(LoadCheckedJob(WriteTwoSessionJob(d, "  depth_cache_mb: 0\n"), {}), StageId::kExtractFrames,
                            SlurmOptions{}))
      << "the depth cache budget is part of the estimate";
}

TEST(SlurmOptions, AnUnknownKeyUnderJobSlurmNamesTheClosest) {
  testing::TempDir d;
  try {
    LoadCheckedJob(WriteTwoSessionJob(d, "  slurm: {partitio: x}\n"), {});
    FAIL() << "no ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("job.slurm.partitio"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("partition"), std::string::npos) << e.what();
  }
}

TEST(SlurmPlan, FreshWorkspaceSubmitsEveryStageOfTheSelectedSessions) {
  testing::TempDir d;
  const JobSpec job = LoadCheckedJob(WriteTwoSessionJob(d), {});
  std::vector<StageArray> arrays = PlanStageArrays(job, RunOptions{}, StageTable().front().id, StageTable().back().id);
  // calibrate_extrinsics runs for camera_lidar sessions only: every other stage is submitted.
  ASSERT_EQ(arrays.size(), StageTable().size() - 1);
  EXPECT_EQ(arrays.front().stage, StageId::kExtractFrames);
  for (const StageArray& a : arrays) EXPECT_EQ(a.tasks, (std::vector<int>{0, 1}));
  RunOptions only_b;
  only_b.sessions = {"b"};
  arrays = PlanStageArrays(job, only_b, StageId::kCacheFeatures, StageId::kAlignPairs);
  ASSERT_EQ(arrays.size(), 3u);
  EXPECT_EQ(arrays.front().stage, StageId::kCacheFeatures);
  EXPECT_EQ(arrays.back().stage, StageId::kAlignPairs);
  for (const StageArray& a : arrays) EXPECT_EQ(a.tasks, std::vector<int>{1}) << "task id = index of b in the job";
}

TEST(SlurmPlan, UpToDateStagesAreNotSubmitted) {
  testing::TempDir d;
  const JobSpec job = LoadCheckedJob(WriteTwoSessionJob(d), {});
  RunOptions o;
  o.quiet = true;
  o.sessions = {"a"};
  ASSERT_EQ(RunStages(job, o, StageId::kExtractFrames, StageId::kExtractFrames), kExitOk);
  o.sessions.clear();
  const std::vector<StageArray> arrays = PlanStageArrays(job, o, StageId::kExtractFrames, StageId::kCacheFeatures);
  ASSERT_EQ(arrays.size(), 2u);
  EXPECT_EQ(arrays[0].tasks, std::vector<int>{1}) << "a's extract_frames is up to date";
  EXPECT_EQ(arrays[1].tasks, (std::vector<int>{0, 1}));
  o.force = true;
  EXPECT_EQ(PlanStageArrays(job, o, StageId::kExtractFrames, StageId::kExtractFrames)[0].tasks,
            (std::vector<int>{0, 1}));
}

TEST(SlurmArraySpec, RangesRoundTrip) {
  EXPECT_EQ(ArraySpec({0, 2, 3, 4, 7}), "0,2-4,7");
  EXPECT_EQ(ArraySpec({5}), "5");
  EXPECT_EQ(ParseArraySpec("0,2-4,7"), (std::vector<int>{0, 2, 3, 4, 7}));
  EXPECT_EQ(ParseArraySpec("0-3%2"), (std::vector<int>{0, 1, 2, 3}));
}

TEST(SlurmWorkspace, ANodeLocalWorkspaceIsRefusedUnlessTheOnlyNodeIsThisHost) {
  const std::vector<std::string> me = {"localhost", "build7"};
  const std::string why = WorkspaceNotSharedReason("/tmp/run/ws", false, {"node01", "node02"}, me);
  EXPECT_NE(why.find("/tmp/run/ws"), std::string::npos) << why;
  EXPECT_NE(why.find("node01, node02"), std::string::npos) << why;
  EXPECT_NE(why.find("every node mounts"), std::string::npos) << why;
  EXPECT_NE(WorkspaceNotSharedReason("/scratch/ws", true, {"node01"}, me).find("tmpfs"), std::string::npos);
  EXPECT_NE(WorkspaceNotSharedReason("/dev/shm/ws", false, {}, me), "") << "no node list: cannot tell, refuse";
  EXPECT_EQ(WorkspaceNotSharedReason("/tmp/ws", false, {"localhost"}, me), "") << "one-node cluster on this host";
  EXPECT_EQ(WorkspaceNotSharedReason("/tmp/ws", true, {"build7"}, me), "");
  EXPECT_EQ(WorkspaceNotSharedReason("/home/u/ws", false, {"node01"}, me), "");
  EXPECT_EQ(WorkspaceNotSharedReason("/tmpdata/ws", false, {"node01"}, me), "") << "only /tmp itself is local";
}

TEST(SlurmStates, MaxArraySizeFromTheClusterConfig) {
  EXPECT_EQ(ParseMaxArraySize("MaxArraySize            = 1001\nMaxJobCount             = 10000\n"), 1001);
  EXPECT_EQ(ParseMaxArraySize("MaxJobCount = 10000\n"), 0);
}

// Lines as Slurm 22.05 prints them (scontrol -o show job; sacct -n -P -X -o JobID,State,ExitCode).
TEST(SlurmStates, ScontrolAndSacctLinesGiveEachTasksStateAndExitCode) {
  const std::map<std::string, TaskState> sc = ParseScontrolJobs(
      "JobId=4 ArrayJobId=3 ArrayTaskId=1 JobName=recon-extract_frames UserId=root(0) JobState=FAILED "
      "Reason=NonZeroExitCode "
      "Dependency=(null) ExitCode=3:0 RunTime=00:00:01\n"
      "JobId=3 ArrayJobId=3 ArrayTaskId=0 JobName=recon-extract_frames JobState=COMPLETED Reason=None ExitCode=0:0\n"
      "JobId=8 ArrayJobId=8 ArrayTaskId=0,2-3 JobName=wrap JobState=PENDING Reason=Dependency ExitCode=0:0\n");
  ASSERT_EQ(sc.size(), 5u);
  EXPECT_EQ(sc.at("3_1").state, "FAILED");
  EXPECT_EQ(sc.at("3_1").exit_code, "3:0");
  EXPECT_EQ(sc.at("3_0").state, "COMPLETED");
  EXPECT_EQ(sc.at("8_3").state, "PENDING");
  EXPECT_EQ(sc.count("8_1"), 0u);
  const std::map<std::string, TaskState> sa =
      ParseSacct("12_0|COMPLETED|0:0\n12_1|CANCELLED by 0|0:0\n12_[2-3]|PENDING|0:0\n");
  ASSERT_EQ(sa.size(), 4u);
  EXPECT_EQ(sa.at("12_1").state, "CANCELLED");
  EXPECT_EQ(sa.at("12_3").state, "PENDING");
}

}  // namespace
}  // namespace recon
