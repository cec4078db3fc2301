// fuse_map end to end on small synthetic sessions with exact ground-truth poses: the map lies on
// the true surface, PCL and Open3D read map.ply back, the mesh option writes a mesh, 1 and 2
// threads give byte-identical maps, and a missing or corrupt trajectory is an error naming the file
// that leaves no map.ply. (PCL is included here only; CMake links it to this test alone.)
#include <gtest/gtest.h>
#if defined(RECON_TEST_WITH_PCL)
#include <pcl/common/common.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_types.h>
#endif

#include <cstdio>
#include <opencv2/imgcodecs.hpp>

#include "pipeline/io/file_util.h"
#include "pipeline/io/manifest.h"
#include "pipeline/io/ply.h"
#include "pipeline/sources/synthetic.h"
#include "pipeline/sources/synthetic_session.h"
#include "pipeline/driver/job_runner.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

constexpr const char* kSynthetic = "{preset: middle, trajectory: trail, num_frames: 6, noise: {enabled: true}}";

std::string WriteJob(const testing::TempDir& d, const std::string& fuse_map) {
  const std::string job = d / "job.yaml";
  testing::WriteText(job, std::string("schema_version: 1\njob: {workspace: ws, threads: 2}\nsessions:\n  - name: s\n"
                                      "    source: synthetic\n    synthetic: ") +
                              kSynthetic + "\nstages:\n  fuse_map: " + fuse_map + "\n");
  return job;
}

int Exec(const std::string& bin, const std::string& args, std::string* out) {
  return testing::RunCommand(testing::BinPath(bin) + " " + args, out);
}

double MeanDistanceMm(const SyntheticScene& scene, const std::vector<Eigen::Vector3f>& pts) {
  double s = 0;
  for (const auto& p : pts) s += scene.DistanceToSurface(p.cast<double>());
  return pts.empty() ? 1e9 : 1000.0 * s / pts.size();
}

// Share of pixels that are not background (black).
double Coverage(const std::string& png) {
  const cv::Mat img = cv::imread(png, cv::IMREAD_COLOR);
  if (img.empty()) return -1;
  int lit = 0;
  for (int v = 0; v < img.rows; ++v)
    for (int u = 0; u < img.cols; ++u) lit += img.at<cv::Vec3b>(v, u) != cv::Vec3b(0, 0, 0);
  return static_cast<double>(lit) / img.total();
}

TEST(FuseMap, ReferencePosesPutTheMapOnTheTrueSurface) {
  testing::TempDir d;
  const std::string job = WriteJob(d, "{poses: reference, mesh: true}");
  std::string out;
  ASSERT_EQ(Exec("recon", "run " + job + " --until fuse_map --quiet", &out), 0) << out;
  const std::string dir = d / "ws/s/60_map";
  const Manifest m = ReadManifest(dir);
  EXPECT_EQ(m.counts.at("frames_fused"), 6);
  EXPECT_EQ(m.counts.at("frames_without_pose"), 0);
  for (const char* f : {"map.ply", "mesh.ply", "stats.yaml", "preview_top.png", "preview_camera.png"}) {
    ASSERT_TRUE(m.outputs.count(f)) << f;
    EXPECT_EQ(Sha256File(dir + "/" + f), m.outputs.at(f)) << f;
  }

  const JobSpec spec = LoadCheckedJob(job, {});
  const SyntheticSession truth(SyntheticOptionsFromSession(spec, spec.sessions[0]));
  const PointCloud map = ReadPlyPointCloud(dir + "/map.ply");
  ASSERT_GT(map.size(), 20000u);
  ASSERT_EQ(map.normals.size(), map.size());
  ASSERT_EQ(map.colors_rgb.size(), map.size());
  EXPECT_EQ(static_cast<int64_t>(map.size()), m.counts.at("points"));
  const double acc_mm = MeanDistanceMm(truth.scene(), map.points);
  EXPECT_LT(acc_mm, 5.0) << "mean distance of map points to the true surface";
  std::printf("map: %zu points, mean distance to the true surface %.2f mm\n", map.size(), acc_mm);
  size_t unit = 0;
  for (const auto& n : map.normals) unit += std::abs(n.norm() - 1.0f) < 1e-3f;
  EXPECT_GT(unit, map.size() * 9 / 10) << "most points carry a unit normal";

  // The mesh option: a TSDF mesh on the same surface.
  const TriangleMesh mesh = ReadPlyMesh(dir + "/mesh.ply");
  EXPECT_GT(mesh.triangles.size(), 20000u);
  EXPECT_EQ(static_cast<int64_t>(mesh.triangles.size()), m.counts.at("triangles"));
  EXPECT_EQ(mesh.colors_rgb.size(), mesh.vertices.size());
  EXPECT_LT(MeanDistanceMm(truth.scene(), mesh.vertices), 5.0) << "mean distance of mesh vertices to the true surface";

  // stats.yaml carries the figures.
  const YAML::Node stats = YAML::LoadFile(dir + "/stats.yaml");
  EXPECT_EQ(stats["frames_fused"].as<int>(), 6);
  EXPECT_EQ(stats["points"].as<size_t>(), map.size());
  EXPECT_GT(stats["peak_rss_bytes"].as<int64_t>(), 0);
  EXPECT_GT(stats["map_memory_bytes"].as<int64_t>(), 0);
  EXPECT_GT(stats["seconds_per_frame"]["integrate"].as<double>(), 0.0);

  // Previews: the camera view of the first frame is mostly covered by the map (it sees the wall),
  // the top view shows something.
  EXPECT_GT(Coverage(dir + "/preview_camera.png"), 0.8);
  EXPECT_GT(Coverage(dir + "/preview_top.png"), 0.005);
  const cv::Mat cam = cv::imread(dir + "/preview_camera.png");
  EXPECT_EQ(cam.cols, 640);
  EXPECT_EQ(cam.rows, 480);

  // PCL reads the same points with the same bounds.
#if defined(RECON_TEST_WITH_PCL)
  pcl::PointCloud<pcl::PointXYZRGBNormal> pc;
  ASSERT_EQ(pcl::io::loadPLYFile(dir + "/map.ply", pc), 0);
  ASSERT_EQ(pc.size(), map.size());
  // map.pcd beside it: the same points, normals and colours.
  pcl::PointCloud<pcl::PointXYZRGBNormal> pcd;
  ASSERT_EQ(pcl::io::loadPCDFile(dir + "/map.pcd", pcd), 0);
  ASSERT_EQ(pcd.size(), map.size());
  for (size_t i = 0; i < map.size(); i += 97) {
    EXPECT_EQ(Eigen::Vector3f(pcd[i].x, pcd[i].y, pcd[i].z), map.points[i]);
    EXPECT_EQ(Eigen::Vector3f(pcd[i].normal_x, pcd[i].normal_y, pcd[i].normal_z), map.normals[i]);
    EXPECT_EQ(pcd[i].r, map.colors_rgb[i][0]);
    EXPECT_EQ(pcd[i].b, map.colors_rgb[i][2]);
    EXPECT_GT(map.normals[i].norm(), 0.99f) << "no zero-length normals in map.ply";
  }
  pcl::PointXYZRGBNormal lo, hi;
  pcl::getMinMax3D(pc, lo, hi);
  Eigen::Vector3f mlo = map.points[0], mhi = map.points[0];
  for (const auto& p : map.points) mlo = mlo.cwiseMin(p), mhi = mhi.cwiseMax(p);
  EXPECT_EQ(Eigen::Vector3f(lo.x, lo.y, lo.z), mlo);
  EXPECT_EQ(Eigen::Vector3f(hi.x, hi.y, hi.z), mhi);
  // Inside the room, up to the depth noise of the far floor and walls (sigma ~1 cm at 2.5 m).
  const Eigen::Vector3d rmin = truth.scene().room_min().array() - 0.05;
  const Eigen::Vector3d rmax = truth.scene().room_max().array() + 0.05;
  EXPECT_TRUE((mlo.cast<double>().array() >= rmin.array()).all() && (mhi.cast<double>().array() <= rmax.array()).all())
      << "map " << mlo.transpose() << " .. " << mhi.transpose() << ", room " << rmin.transpose() << " .. "
      << rmax.transpose();
  EXPECT_EQ(pc[0].r, map.colors_rgb[0][0]);
  EXPECT_EQ(pc[0].g, map.colors_rgb[0][1]);
  EXPECT_EQ(pc[0].b, map.colors_rgb[0][2]);
  EXPECT_FLOAT_EQ(pc[0].normal_x, map.normals[0].x());
#else
  std::printf("SKIPPED PCL read-back: built with RECON_WITH_PCL=OFF\n");
#endif

  // Open3D reads it too, when installed.
  std::string py;
  if (testing::RunCommand("/usr/bin/python3 -c 'import open3d' 2>&1", &py) != 0) {
    GTEST_SKIP() << "SKIPPED Open3D read-back: /usr/bin/python3 cannot import open3d (" << py << ")";
  }
  ASSERT_EQ(
      testing::RunCommand("(/usr/bin/python3 -c 'import open3d as o3d, sys; p = o3d.io.read_point_cloud(sys.argv[1]); "
                          "print(len(p.points), int(p.has_normals()), int(p.has_colors()))' " +
                              dir + "/map.ply) 2>/dev/null",
                          &py),
      0)
      << py;
  EXPECT_EQ(py, std::to_string(map.size()) + " 1 1\n");
}

TEST(FuseMap, ByteIdenticalWithOneAndTwoThreads) {
  testing::TempDir a, b;
  const std::string ja = WriteJob(a, "{poses: reference, mesh: true, preview: false}");
  const std::string jb = WriteJob(b, "{poses: reference, mesh: true, preview: false}");
  std::string out;
  ASSERT_EQ(Exec("recon", "run " + ja + " --until fuse_map --threads 1 --quiet", &out), 0) << out;
  ASSERT_EQ(Exec("recon", "run " + jb + " --until fuse_map --threads 2 --quiet", &out), 0) << out;
  for (const char* f : {"60_map/map.ply", "60_map/mesh.ply"})
    EXPECT_EQ(Sha256File(a / (std::string("ws/s/") + f)), Sha256File(b / (std::string("ws/s/") + f))) << f;
  EXPECT_FALSE(FileExists(a / "ws/s/60_map/preview_top.png"));
}

// recon-fuse-map on the job exits 3 with every one of `needles` in its output and writes no map.
void ExpectBadInput(const testing::TempDir& d, const std::string& job, const std::string& args,
                    const std::vector<std::string>& needles) {
  std::string out;
  EXPECT_EQ(Exec("recon-fuse-map", "--job " + job + args + " --quiet", &out), 3) << out;
  for (const auto& n : needles) EXPECT_NE(out.find(n), std::string::npos) << "'" << n << "' not in: " << out;
  EXPECT_FALSE(FileExists(d / "ws/s/60_map/map.ply"));
  EXPECT_FALSE(FileExists(d / "ws/s/60_map/manifest.yaml"));
}

TEST(FuseMap, MissingPoseStageIsAnErrorNamingItsManifest) {
  testing::TempDir d;
  std::string out;
  const std::string job = WriteJob(d, "{}");
  ASSERT_EQ(Exec("recon", "run " + job + " --until extract_frames --quiet", &out), 0) << out;
  // Default poses (refined) without refine_bundle: names 50_refined/manifest.yaml, suggests odometry.
  ExpectBadInput(d, job, "", {"50_refined/manifest.yaml", "--set stages.fuse_map.poses=odometry"});
  ExpectBadInput(d, job, " --set stages.fuse_map.poses=odometry", {"40_pairwise/manifest.yaml", "align_pairs"});
}

TEST(FuseMap, CorruptOrUnlistedTrajectoryIsAnErrorNamingTheFile) {
  testing::TempDir d;
  std::string out;
  const std::string job = WriteJob(d, "{poses: reference}");
  ASSERT_EQ(Exec("recon", "run " + job + " --until extract_frames --quiet", &out), 0) << out;
  const std::string ref = d / "ws/s/10_frames/reference.tum";
  const std::string good = testing::ReadText(ref);
  testing::WriteText(ref, good.substr(0, good.size() / 2) + "\n1000.1 0 0 zero 0 0 0 1\n");
  // Found before fuse_map reads it (stage/verify.h); extract_frames is no longer complete.
  ExpectBadInput(d, job, "", {"10_frames/reference.tum: content differs from the SHA-256 in the manifest"});
  EXPECT_FALSE(FileExists(d / "ws/s/10_frames/manifest.yaml"));
  ASSERT_EQ(Exec("recon", "run " + job + " --until extract_frames --quiet", &out), 0) << out;
  EXPECT_EQ(testing::ReadText(ref), good);
  // A trajectory that is present but not listed in the manifest (left by an older run) is not used.
  Manifest m = ReadManifest(d / "ws/s/10_frames");
  m.outputs.erase("reference.tum");
  WriteManifest(d / "ws/s/10_frames", &m);
  ExpectBadInput(d, job, "", {"10_frames/reference.tum: not listed in 10_frames/manifest.yaml"});
}

TEST(FuseMap, OdometryPosesFromAlignPairs) {
  testing::TempDir d;
  std::string out;
  const std::string job = WriteJob(d, "{poses: odometry, preview: false}");
  ASSERT_EQ(Exec("recon", "run " + job + " --until fuse_map --quiet", &out), 0) << out;
  const Manifest m = ReadManifest(d / "ws/s/60_map");
  EXPECT_EQ(m.counts.at("frames_fused"), 6);
  EXPECT_TRUE(m.inputs.count("poses"));
  EXPECT_GT(m.counts.at("points"), 20000);
  // Up to date on a second run; a changed option reruns.
  ASSERT_EQ(Exec("recon", "run " + job + " --only fuse_map", &out), 0) << out;
  EXPECT_NE(out.find("up to date"), std::string::npos) << out;
  ASSERT_EQ(
      Exec("recon", "run " + job + " --only fuse_map --set stages.fuse_map.voxel.voxel_size_m=0.02 --quiet", &out), 0)
      << out;
  EXPECT_LT(ReadManifest(d / "ws/s/60_map").counts.at("points"), m.counts.at("points"));
  // The --poses shorthand is --set stages.fuse_map.poses=...: reference poses need no pose stage.
  ASSERT_EQ(Exec("recon-fuse-map", "--job " + job + " --poses reference --quiet", &out), 0) << out;
  EXPECT_FALSE(ReadManifest(d / "ws/s/60_map").inputs.count("poses"));
  // The listed odometry file removed: an error naming it.
  std::remove((d / "ws/s/40_pairwise/trajectory.tum").c_str());
  // Found before fuse_map starts (stage/verify.h): align_pairs is no longer complete, so a plain run
  // recomputes it; the earlier map stays until then.
  EXPECT_EQ(Exec("recon-fuse-map", "--job " + job + " --force --quiet", &out), 3) << out;
  EXPECT_NE(out.find("40_pairwise/trajectory.tum: missing"), std::string::npos) << out;
  EXPECT_FALSE(FileExists(d / "ws/s/40_pairwise/manifest.yaml"));
  ASSERT_EQ(Exec("recon", "run " + job + " --until fuse_map --quiet", &out), 0) << out;
  EXPECT_TRUE(FileExists(d / "ws/s/40_pairwise/trajectory.tum"));
}

TEST(FuseMap, BadOptionIsAJobErrorNamingTheKey) {
  testing::TempDir d;
  std::string out;
  const std::string job = WriteJob(d, "{voxel: {voxel_size_m: 0.01, surface_projection_radius_m: 0.5}}");
  EXPECT_EQ(Exec("recon", "run " + job + " --quiet", &out), 2) << out;
  EXPECT_NE(out.find("stages.fuse_map.voxel.surface_projection_radius_m"), std::string::npos) << out;
  const std::string job2 = WriteJob(d, "{poses: groundtruth}");
  EXPECT_EQ(Exec("recon", "run " + job2 + " --quiet", &out), 2) << out;
  EXPECT_NE(out.find("stages.fuse_map.poses"), std::string::npos) << out;
}

}  // namespace
}  // namespace recon
