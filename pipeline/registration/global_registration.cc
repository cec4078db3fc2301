// FPFH + correspondence RANSAC + ICP (see global_registration.h). PCL only for the normals, the
// descriptors and the descriptor k-d tree.
#include "pipeline/registration/global_registration.h"

#include <pcl/features/fpfh.h>
#include <pcl/features/normal_3d.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>

#include "pipeline/core/error.h"
#include "pipeline/core/rigid_fit.h"
#include "pipeline/core/seed.h"

namespace recon {
namespace {

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

struct Described {
  std::vector<Eigen::Vector3d> points;  // keypoints with a finite descriptor
  pcl::PointCloud<pcl::FPFHSignature33>::Ptr descriptors{new pcl::PointCloud<pcl::FPFHSignature33>};
};

// Steps 1-2 of the header: downsample, normals towards the viewpoint, FPFH.
Described Describe(const RegistrationCloud& cloud_in, const GlobalRegistrationOptions& o) {
  RegistrationCloud cloud = o.voxel_size_m > 0 ? VoxelDownsample(cloud_in, o.voxel_size_m) : cloud_in;
  Described out;
  if (cloud.size() < 3) return out;
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz(new pcl::PointCloud<pcl::PointXYZ>);
  xyz->resize(cloud.size());
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < cloud.size(); ++i) {
    (*xyz)[i].getVector3fMap() = cloud.points[i].cast<float>();
    centroid += cloud.points[i];
  }
  centroid /= double(cloud.size());
  const Eigen::Vector3d vp = o.normal_viewpoint == NormalViewpoint::kCentroid ? centroid : Eigen::Vector3d::Zero();

  pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
  pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> ne;
  ne.setInputCloud(xyz);
  ne.setSearchMethod(tree);
  ne.setRadiusSearch(o.normal_radius_m);
  ne.setViewPoint(float(vp.x()), float(vp.y()), float(vp.z()));
  pcl::PointCloud<pcl::Normal> normals;
  ne.compute(normals);

  // Points without a normal (too few neighbours) carry no descriptor and are dropped.
  pcl::PointCloud<pcl::PointXYZ>::Ptr kept(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::PointCloud<pcl::Normal>::Ptr kept_normals(new pcl::PointCloud<pcl::Normal>);
  for (size_t i = 0; i < cloud.size(); ++i) {
    if (!normals[i].getNormalVector3fMap().allFinite()) continue;
    kept->push_back((*xyz)[i]);
    kept_normals->push_back(normals[i]);
  }
  if (kept->size() < 3) return out;
  pcl::FPFHEstimation<pcl::PointXYZ, pcl::Normal, pcl::FPFHSignature33> fpfh;
  pcl::search::KdTree<pcl::PointXYZ>::Ptr kept_tree(new pcl::search::KdTree<pcl::PointXYZ>);
  fpfh.setInputCloud(kept);
  fpfh.setInputNormals(kept_normals);
  fpfh.setSearchMethod(kept_tree);
  fpfh.setRadiusSearch(o.feature_radius_m);
  pcl::PointCloud<pcl::FPFHSignature33> desc;
  fpfh.compute(desc);
  for (size_t i = 0; i < kept->size(); ++i) {
    bool finite = true;
    for (float h : desc[i].histogram) finite = finite && std::isfinite(h);
    if (!finite) continue;
    out.points.push_back((*kept)[i].getVector3fMap().cast<double>());
    out.descriptors->push_back(desc[i]);
  }
  return out;
}

// Step 3: nearest target descriptor of every source descriptor (optionally mutual).
std::vector<std::pair<int, int>> MatchDescriptors(const Described& s, const Described& t, bool mutual) {
  std::vector<std::pair<int, int>> out;
  if (s.points.empty() || t.points.empty()) return out;
  pcl::KdTreeFLANN<pcl::FPFHSignature33> t_tree, s_tree;
  t_tree.setInputCloud(t.descriptors);
  if (mutual) s_tree.setInputCloud(s.descriptors);
  pcl::Indices idx(1);
  std::vector<float> d2(1);
  for (size_t i = 0; i < s.points.size(); ++i) {
    if (t_tree.nearestKSearch((*s.descriptors)[i], 1, idx, d2) < 1) continue;
    const int j = idx[0];
    if (mutual) {
      if (s_tree.nearestKSearch((*t.descriptors)[j], 1, idx, d2) < 1 || idx[0] != int(i)) continue;
    }
    out.push_back({int(i), j});
  }
  return out;
}

int CountInliers(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& tgt, const Rigid3d& T,
                 double max_d2, std::vector<Eigen::Vector3d>* in_s = nullptr,
                 std::vector<Eigen::Vector3d>* in_t = nullptr) {
  int n = 0;
  for (size_t k = 0; k < src.size(); ++k) {
    if ((T * src[k] - tgt[k]).squaredNorm() > max_d2) continue;
    ++n;
    if (in_s) in_s->push_back(src[k]);
    if (in_t) in_t->push_back(tgt[k]);
  }
  return n;
}

}  // namespace

Choices<NormalViewpoint> NormalViewpointChoices() {
  return {{"centroid", NormalViewpoint::kCentroid}, {"origin", NormalViewpoint::kOrigin}};
}

void GlobalRegistrationOptions::Check() const {
  auto fail = [](const std::string& field, const std::string& rule, double v) {
    throw ConfigError(rule + ", got " + std::to_string(v), "global_registration." + field);
  };
  if (!(voxel_size_m >= 0) || !std::isfinite(voxel_size_m)) fail("voxel_size_m", "must be >= 0 (m)", voxel_size_m);
  if (!(normal_radius_m > 0) || !std::isfinite(normal_radius_m))
    fail("normal_radius_m", "must be > 0 (m)", normal_radius_m);
  if (!(feature_radius_m > normal_radius_m) || !std::isfinite(feature_radius_m))
    fail("feature_radius_m", "must be > normal_radius_m (m)", feature_radius_m);
  if (!(inlier_distance_m > 0)) fail("inlier_distance_m", "must be > 0 (m)", inlier_distance_m);
  if (!(edge_similarity > 0 && edge_similarity < 1)) fail("edge_similarity", "must be in (0, 1)", edge_similarity);
  if (max_iterations < 1) fail("max_iterations", "must be >= 1", max_iterations);
  if (!(confidence > 0 && confidence < 1)) fail("confidence", "must be in (0, 1)", confidence);
  if (min_inliers < 3) fail("min_inliers", "must be >= 3", min_inliers);
  if (!(min_fitness >= 0 && min_fitness <= 1)) fail("min_fitness", "must be in [0, 1]", min_fitness);
  icp.Check();
}

GlobalRegistrationResult RegisterGlobal(const RegistrationCloud& source, const RegistrationCloud& target,
                                        const GlobalRegistrationOptions& o) {
  o.Check();
  GlobalRegistrationResult r;
  const Clock::time_point t0 = Clock::now();
  const Described ds = Describe(source, o), dt = Describe(target, o);
  r.num_source_keypoints = int(ds.points.size());
  r.num_target_keypoints = int(dt.points.size());
  const std::vector<std::pair<int, int>> matches = MatchDescriptors(ds, dt, o.mutual_filter);
  r.num_correspondences = int(matches.size());
  r.feature_seconds = SecondsSince(t0);
  if (matches.size() < 3) {
    r.status = "too_few_points";
    return r;
  }

  // Step 4: RANSAC on 3-samples with polygonal prerejection.
  const Clock::time_point t1 = Clock::now();
  std::vector<Eigen::Vector3d> src(matches.size()), tgt(matches.size());
  for (size_t k = 0; k < matches.size(); ++k) {
    src[k] = ds.points[matches[k].first];
    tgt[k] = dt.points[matches[k].second];
  }
  const double max_d2 = o.inlier_distance_m * o.inlier_distance_m;
  // Sample edges shorter than this cannot fix a rotation against the inlier noise.
  const double min_edge = 2.0 * o.inlier_distance_m;
  std::mt19937_64 rng(MixSeed64(uint64_t(o.seed)));
  std::uniform_int_distribution<size_t> pick(0, matches.size() - 1);
  int best = 0;
  Rigid3d best_T;
  double needed = double(o.max_iterations);
  int it = 0;
  for (; it < o.max_iterations && it < needed; ++it) {
    size_t k[3] = {pick(rng), pick(rng), pick(rng)};
    if (k[0] == k[1] || k[0] == k[2] || k[1] == k[2]) continue;
    bool similar = true;
    for (int a = 0; a < 3 && similar; ++a) {
      const int b = (a + 1) % 3;
      const double ls = (src[k[a]] - src[k[b]]).norm(), lt = (tgt[k[a]] - tgt[k[b]]).norm();
      similar = ls >= min_edge && lt >= min_edge && std::min(ls, lt) >= o.edge_similarity * std::max(ls, lt);
    }
    if (!similar) continue;
    const RigidFitResult fit = FitRigid({src[k[0]], src[k[1]], src[k[2]]}, {tgt[k[0]], tgt[k[1]], tgt[k[2]]});
    if (!fit.ok()) continue;
    const int n = CountInliers(src, tgt, fit.target_from_source, max_d2);
    if (n <= best) continue;
    best = n;
    best_T = fit.target_from_source;
    const double w = double(best) / double(matches.size());
    const double p_all_inliers = w * w * w;
    needed = p_all_inliers >= 1.0 ? 0.0 : std::log(1.0 - o.confidence) / std::log(1.0 - p_all_inliers);
  }
  r.ransac_iterations = it;
  if (best < 3) {
    r.status = "no_hypothesis";
    r.ransac_seconds = SecondsSince(t1);
    return r;
  }
  // Refit on the inliers until the inlier set stops growing (a few rounds at most).
  for (int round = 0; round < 5; ++round) {
    std::vector<Eigen::Vector3d> in_s, in_t;
    CountInliers(src, tgt, best_T, max_d2, &in_s, &in_t);
    const RigidFitResult fit = FitRigid(in_s, in_t);
    if (!fit.ok()) break;
    const int n = CountInliers(src, tgt, fit.target_from_source, max_d2);
    if (n < best) break;
    const bool grew = n > best;
    best = n;
    best_T = fit.target_from_source;
    if (!grew) break;
  }
  r.num_inliers = best;
  r.ransac_target_from_source = best_T;
  r.target_from_source = best_T;
  r.ransac_seconds = SecondsSince(t1);
  if (best < o.min_inliers) {
    r.status = "too_few_inliers";
    return r;
  }

  // Step 5: ICP on the full clouds.
  if (o.refine_icp) {
    const Clock::time_point t2 = Clock::now();
    r.icp = RefineIcp(source, target, best_T, o.icp);
    r.icp_seconds = SecondsSince(t2);
    r.target_from_source = r.icp.target_from_source;
    if (r.icp.fitness < o.min_fitness) {
      r.status = "low_fitness";
      return r;
    }
  }
  r.success = true;
  r.status = "ok";
  return r;
}

}  // namespace recon
