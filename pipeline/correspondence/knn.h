// Exact k-nearest-neighbour search among a small 3-D point set (a few thousand points), used by
// the area filter's nearest-triangle selection (filters.h, TriangleSelection::kNearest).
//
// For every point a, the k points b != a with the smallest (d2, b), d2 = (p_b - p_a).squaredNorm()
// in double, ascending in that order: ties in distance go to the smaller index, so the result is
// exactly that of a brute-force scan sorted by (d2, index), with any point layout (duplicates
// included). A k-d tree (median splits on the widest axis, leaves of up to 8 points) answers each
// query in about O(log n + k) instead of O(n); pruning is exact (a subtree is skipped only when
// its splitting plane is farther than the current k-th candidate; floating-point subtraction is
// monotonic, so no point nearer than the plane bound is ever skipped).
// Pure function, deterministic, thread safe.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace recon {

// out: n rows of k indices (row-major, out[a * k + m]); k must be <= n - 1.
void NearestNeighbours(const std::vector<Eigen::Vector3d>& points, int k, std::vector<int>* out);
// The reference: brute force, same result (for tests and the benchmark).
void NearestNeighboursBruteForce(const std::vector<Eigen::Vector3d>& points, int k, std::vector<int>* out);

}  // namespace recon
