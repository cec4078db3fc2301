// The only translation unit that includes PCL (slow to compile; keep it that way).
#include <pcl/features/normal_3d.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/gicp.h>
#include <pcl/registration/icp.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <unordered_map>

#include "pipeline/core/error.h"
#include "pipeline/registration/icp.h"

namespace recon {
namespace {

using Matrix4 = Eigen::Matrix4d;

// PCL keeps the iteration count and convergence state protected; these expose them.
template <class Base> class Icp : public Base {
 public:
  int Iterations() const { return this->nr_iterations_; }
  int State() const { return static_cast<int>(this->convergence_criteria_->getConvergenceState()); }
};
template <class Base> class Gicp : public Base {
 public:
  int Iterations() const { return this->nr_iterations_; }
};
using ConvergenceState = pcl::registration::DefaultConvergenceCriteria<double>;

// Exact nearest neighbour within a fixed radius r, on a hash grid of cell size 2r: the query
// ball meets at most 2 cells per axis, so 8 cells are visited. Replaces PCL's FLANN tree for
// ICP correspondences: Debian's FLANN opens an OpenMP region (and makes a futex system call) for
// every single-point query, which made a 19k-point ICP spend most of its time in the kernel.
class RadiusGrid {
 public:
  RadiusGrid() = default;
  RadiusGrid(const std::vector<Eigen::Vector3f>& pts, double radius) { Build(pts, radius); }
  void Build(const std::vector<Eigen::Vector3f>& pts, double radius) {
    pts_ = pts;
    inv_ = 0.5 / radius;
    r2_ = radius * radius;
    std::vector<std::pair<uint64_t, uint32_t>> keyed(pts_.size());
    for (size_t i = 0; i < pts_.size(); ++i) {
      const Eigen::Vector3d c = (pts_[i].cast<double>() * inv_).array().floor();
      keyed[i] = {Key(int64_t(c.x()), int64_t(c.y()), int64_t(c.z())), uint32_t(i)};
    }
    std::sort(keyed.begin(), keyed.end());
    order_.resize(keyed.size());
    sorted_.resize(keyed.size());
    cells_.clear();
    cells_.reserve(keyed.size());
    for (size_t i = 0; i < keyed.size(); ++i) {
      order_[i] = keyed[i].second;
      sorted_[i] = pts_[keyed[i].second];  // cell-contiguous copy: queries scan memory in order
      if (i == 0 || keyed[i].first != keyed[i - 1].first) cells_[keyed[i].first] = {uint32_t(i), uint32_t(i)};
      cells_[keyed[i].first].second = uint32_t(i + 1);
    }
  }
  // Index of the nearest point within the radius (ties: lowest index) and its squared distance;
  // -1 and +inf when there is none.
  std::pair<int, float> Nearest(const Eigen::Vector3f& q) const {
    const Eigen::Vector3d s = q.cast<double>() * inv_;
    const Eigen::Vector3d f = s.array().floor();
    int64_t lo[3];
    for (int a = 0; a < 3; ++a) lo[a] = int64_t(f(a)) - (s(a) - f(a) < 0.5 ? 1 : 0);
    int best = -1;
    float best_d2 = std::numeric_limits<float>::infinity();
    for (int dx = 0; dx < 2; ++dx)
      for (int dy = 0; dy < 2; ++dy)
        for (int dz = 0; dz < 2; ++dz) {
          const auto it = cells_.find(Key(lo[0] + dx, lo[1] + dy, lo[2] + dz));
          if (it == cells_.end()) continue;
          for (uint32_t k = it->second.first; k < it->second.second; ++k) {
            const float d2 = (sorted_[k] - q).squaredNorm();
            if (d2 < best_d2 || (d2 == best_d2 && int(order_[k]) < best)) {
              best_d2 = d2;
              best = int(order_[k]);
            }
          }
        }
    if (best_d2 > r2_) return {-1, std::numeric_limits<float>::infinity()};
    return {best, best_d2};
  }

 private:
  static uint64_t Key(int64_t x, int64_t y, int64_t z) {
    const uint64_t m = (1ull << 21) - 1;  // +-1e6 cells per axis: +-50 km at 5 cm
    return ((uint64_t(x) & m) << 42) | ((uint64_t(y) & m) << 21) | (uint64_t(z) & m);
  }
  struct Hash {
    size_t operator()(uint64_t k) const { return size_t(k * 0x9E3779B97F4A7C15ull >> 17); }
  };
  std::vector<Eigen::Vector3f> pts_, sorted_;
  std::vector<uint32_t> order_;
  std::unordered_map<uint64_t, std::pair<uint32_t, uint32_t>, Hash> cells_;
  double inv_ = 1.0;
  double r2_ = 1.0;
};

// The grid behind PCL's search interface, for CorrespondenceEstimation (k = 1 queries only).
template <typename PointT> class RadiusGridSearch : public pcl::search::KdTree<PointT> {
 public:
  using Base = pcl::search::KdTree<PointT>;
  explicit RadiusGridSearch(double radius) : Base(false), radius_(radius) {}
  void setInputCloud(const typename Base::PointCloudConstPtr& cloud,
                     const pcl::IndicesConstPtr& indices = pcl::IndicesConstPtr()) override {
    RECON_CHECK(!indices);  // whole clouds only
    this->input_ = cloud;
    std::vector<Eigen::Vector3f> pts(cloud->size());
    for (size_t i = 0; i < cloud->size(); ++i) pts[i] = (*cloud)[i].getVector3fMap();
    grid_.Build(pts, radius_);
  }
  int nearestKSearch(const PointT& p, int k, pcl::Indices& k_indices,
                     std::vector<float>& k_sqr_distances) const override {
    RECON_CHECK(k == 1);
    k_indices.resize(1);
    k_sqr_distances.resize(1);
    const auto [i, d2] = grid_.Nearest(p.getVector3fMap());
    // Nothing within the radius: index 0 with an infinite distance, which every caller rejects.
    k_indices[0] = i < 0 ? 0 : i;
    k_sqr_distances[0] = d2;
    return 1;
  }

 private:
  double radius_;
  RadiusGrid grid_;
};

pcl::PointCloud<pcl::PointXYZ>::Ptr ToXyz(const RegistrationCloud& c) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr out(new pcl::PointCloud<pcl::PointXYZ>);
  out->resize(c.size());
  for (size_t i = 0; i < c.size(); ++i) (*out)[i].getVector3fMap() = c.points[i].cast<float>();
  return out;
}

pcl::PointCloud<pcl::PointNormal>::Ptr ToPointNormal(const RegistrationCloud& c) {
  pcl::PointCloud<pcl::PointNormal>::Ptr out(new pcl::PointCloud<pcl::PointNormal>);
  out->resize(c.size());
  const bool nrm = c.has_normals();
  for (size_t i = 0; i < c.size(); ++i) {
    pcl::PointNormal& p = (*out)[i];
    p.getVector3fMap() = c.points[i].cast<float>();
    p.getNormalVector3fMap() = nrm ? Eigen::Vector3f(c.normals[i].cast<float>()) : Eigen::Vector3f::Zero();
    p.curvature = 0;
  }
  return out;
}

// Normals from the 10 nearest neighbours (clouds that come without them, e.g. sparse feature sets).
RegistrationCloud WithNormals(const RegistrationCloud& c) {
  if (c.has_normals()) return c;
  auto xyz = ToXyz(c);
  pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> ne;
  ne.setInputCloud(xyz);
  pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
  ne.setSearchMethod(tree);
  ne.setKSearch(10);
  pcl::PointCloud<pcl::Normal> normals;
  ne.compute(normals);
  RegistrationCloud out;
  for (size_t i = 0; i < c.size(); ++i) {
    const Eigen::Vector3f n = normals[i].getNormalVector3fMap();
    if (!n.allFinite() || n.norm() < 0.5f) continue;  // PCL marks failures with NaN
    out.points.push_back(c.points[i]);
    out.normals.push_back(n.cast<double>().normalized());
  }
  return out;
}

// Scoring shared by all methods (see icp.h).
void Score(const RegistrationCloud& source, const RegistrationCloud& target, const IcpOptions& o, IcpResult* r) {
  std::vector<Eigen::Vector3f> tp(target.size());
  for (size_t i = 0; i < target.size(); ++i) tp[i] = target.points[i].cast<float>();
  const RadiusGrid grid(tp, o.max_correspondence_distance_m);
  const double max_d2 = o.max_correspondence_distance_m * o.max_correspondence_distance_m;
  const bool plane = target.has_normals();
  std::vector<Eigen::Vector3d> src_in, nrm_in;
  src_in.reserve(source.size());
  if (plane) nrm_in.reserve(source.size());
  double sum_sq = 0;
  for (const Eigen::Vector3d& p : source.points) {
    const Eigen::Vector3d q = r->target_from_source * p;
    const int idx = grid.Nearest(q.cast<float>()).first;
    if (idx < 0) continue;
    // Distance in double against the double target point (the grid works in float).
    const double dd = (target.points[idx] - q).squaredNorm();
    if (dd > max_d2) continue;
    sum_sq += dd;
    src_in.push_back(p);
    if (plane) nrm_in.push_back(target.normals[idx]);
  }
  r->num_inliers = static_cast<int>(src_in.size());
  r->fitness = source.size() > 0 ? double(src_in.size()) / source.size() : 0.0;
  r->inlier_rmse_m = src_in.empty() ? 0.0 : std::sqrt(sum_sq / src_in.size());
  r->information = plane ? PointToPlaneInformation(src_in, nrm_in, r->target_from_source, o.information_sigma_m)
                         : PointToPointInformation(src_in, r->target_from_source, o.information_sigma_m);
  // Neighbouring residuals of a dense cloud share their errors (calibration, surface bias): count
  // at most information_max_points of them as independent.
  if (o.information_max_points > 0 && src_in.size() > size_t(o.information_max_points))
    r->information *= double(o.information_max_points) / double(src_in.size());
}

}  // namespace

Choices<IcpMethod> IcpMethodChoices() {
  return {{"point_to_point", IcpMethod::kPointToPoint},
          {"point_to_plane", IcpMethod::kPointToPlane},
          {"generalized", IcpMethod::kGeneralized}};
}

void IcpOptions::Check() const {
  auto fail = [](const std::string& field, const std::string& rule, double v) {
    throw ConfigError(rule + ", got " + std::to_string(v), "icp." + field);
  };
  if (!(max_correspondence_distance_m > 0) || !std::isfinite(max_correspondence_distance_m))
    fail("max_correspondence_distance_m", "must be > 0 (m)", max_correspondence_distance_m);
  if (max_iterations < 1) fail("max_iterations", "must be >= 1", max_iterations);
  if (!(transformation_epsilon >= 0)) fail("transformation_epsilon", "must be >= 0", transformation_epsilon);
  if (!(fitness_epsilon >= 0)) fail("fitness_epsilon", "must be >= 0", fitness_epsilon);
  if (gicp_k_neighbors < 3) fail("gicp_k_neighbors", "must be >= 3", gicp_k_neighbors);
  if (!(information_sigma_m > 0)) fail("information_sigma_m", "must be > 0 (m)", information_sigma_m);
  if (information_max_points < 0) fail("information_max_points", "must be >= 0 (0 = no cap)", information_max_points);
  cloud.Check();
}

namespace {

// Point-to-point and point-to-plane ICP share everything but the point type: a radius-grid search
// on the target, the options' stopping rules, and the reading of PCL's convergence state.
template <class IcpT, class CloudPtr>
Matrix4 AlignIcp(IcpT* icp, const CloudPtr& source, const CloudPtr& target, const Matrix4& guess, const IcpOptions& o,
                 IcpResult* r) {
  using Point = typename CloudPtr::element_type::PointType;
  icp->setInputSource(source);
  icp->setInputTarget(target);
  auto grid = std::make_shared<RadiusGridSearch<Point>>(o.max_correspondence_distance_m);
  grid->setInputCloud(target);
  icp->setSearchMethodTarget(grid, /*force_no_recompute=*/true);
  icp->setMaxCorrespondenceDistance(o.max_correspondence_distance_m);
  icp->setMaximumIterations(o.max_iterations);
  icp->setTransformationEpsilon(o.transformation_epsilon);
  icp->setEuclideanFitnessEpsilon(o.fitness_epsilon);
  pcl::PointCloud<Point> aligned;
  icp->align(aligned, guess);
  r->iterations = icp->Iterations();
  const int state = icp->State();
  r->converged = icp->hasConverged() && state != ConvergenceState::CONVERGENCE_CRITERIA_ITERATIONS;
  r->status = state == ConvergenceState::CONVERGENCE_CRITERIA_NO_CORRESPONDENCES ? "no_correspondences"
              : state == ConvergenceState::CONVERGENCE_CRITERIA_ITERATIONS       ? "max_iterations"
              : r->converged                                                     ? "converged"
                                                                                 : "failed";
  return icp->getFinalTransformation();
}

}  // namespace

IcpResult RefineIcp(const RegistrationCloud& source_in, const RegistrationCloud& target_in,
                    const Rigid3d& initial_target_from_source, const IcpOptions& o) {
  o.Check();
  IcpResult r;
  r.target_from_source = initial_target_from_source;
  r.status = "too_few_points";
  const bool need_normals = o.method == IcpMethod::kPointToPlane;
  const RegistrationCloud target = need_normals ? WithNormals(target_in) : target_in;
  const RegistrationCloud& source = source_in;
  r.num_source_points = static_cast<int>(source.size());
  r.num_target_points = static_cast<int>(target.size());
  const size_t min_points = std::max<size_t>(10, o.method == IcpMethod::kGeneralized ? o.gicp_k_neighbors + 1 : 0);
  if (source.size() < min_points || target.size() < min_points) return r;

  const Matrix4 guess = initial_target_from_source.ToMatrix();
  Matrix4 final_m = guess;
  auto target_xyz = ToXyz(target);
  if (o.method == IcpMethod::kPointToPlane) {
    Icp<pcl::IterativeClosestPointWithNormals<pcl::PointNormal, pcl::PointNormal, double>> icp;
    final_m = AlignIcp(&icp, ToPointNormal(source), ToPointNormal(target), guess, o, &r);
  } else if (o.method == IcpMethod::kPointToPoint) {
    Icp<pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ, double>> icp;
    final_m = AlignIcp(&icp, ToXyz(source), target_xyz, guess, o, &r);
  } else {
    Gicp<pcl::GeneralizedIterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ, double>> gicp;
    gicp.setInputSource(ToXyz(source));
    gicp.setInputTarget(target_xyz);
    gicp.setMaxCorrespondenceDistance(o.max_correspondence_distance_m);
    gicp.setMaximumIterations(o.max_iterations);
    gicp.setCorrespondenceRandomness(o.gicp_k_neighbors);
    gicp.setTransformationEpsilon(std::sqrt(o.transformation_epsilon));
    gicp.setRotationEpsilon(std::sqrt(2.0 * o.transformation_epsilon));
    pcl::PointCloud<pcl::PointXYZ> aligned;
    gicp.align(aligned, guess);
    final_m = gicp.getFinalTransformation();
    r.iterations = gicp.Iterations();
    // PCL's GICP also reports convergence when it stops at max_iterations.
    r.converged = gicp.hasConverged() && r.iterations < o.max_iterations;
    r.status = r.converged ? "converged" : gicp.hasConverged() ? "max_iterations" : "failed";
  }
  if (final_m.allFinite()) {
    r.target_from_source = Rigid3d::FromMatrix(final_m);
  } else {
    r.converged = false;
    r.status = "failed";
  }
  Score(source, target, o, &r);
  return r;
}

IcpResult RefineIcpDepth(const cv::Mat& source_depth_m, const Intrinsics& source_intrinsics,
                         const cv::Mat& target_depth_m, const Intrinsics& target_intrinsics,
                         const Rigid3d& initial_target_from_source, const IcpOptions& o) {
  o.Check();
  DepthCloudOptions source_opts = o.cloud;
  // Source normals are unused by the point-to-plane and GICP steps implemented here.
  source_opts.compute_normals = false;
  const RegistrationCloud source = CloudFromDepth(source_depth_m, source_intrinsics, source_opts);
  DepthCloudOptions target_opts = o.cloud;
  if (o.method == IcpMethod::kPointToPlane) target_opts.compute_normals = true;
  const RegistrationCloud target = CloudFromDepth(target_depth_m, target_intrinsics, target_opts);
  return RefineIcp(source, target, initial_target_from_source, o);
}

IcpResult ScoreAlignment(const RegistrationCloud& source, const RegistrationCloud& target_in,
                         const Rigid3d& target_from_source, const IcpOptions& o) {
  o.Check();
  const RegistrationCloud target = o.method == IcpMethod::kPointToPlane ? WithNormals(target_in) : target_in;
  IcpResult r;
  r.status = "scored";
  r.target_from_source = target_from_source;
  r.num_source_points = static_cast<int>(source.size());
  r.num_target_points = static_cast<int>(target.size());
  Score(source, target, o, &r);
  return r;
}

IcpResult RefineIcpMetascan(const RegistrationCloud& source, const std::vector<RegistrationCloud>& registered_world,
                            const Rigid3d& initial_world_from_source, const IcpOptions& o) {
  RegistrationCloud world = MergeClouds(registered_world);
  if (o.cloud.voxel_size_m > 0) world = VoxelDownsample(world, o.cloud.voxel_size_m);
  return RefineIcp(source, world, initial_world_from_source, o);
}

}  // namespace recon
