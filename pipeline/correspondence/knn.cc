#include "pipeline/correspondence/knn.h"

#include <algorithm>
#include <numeric>
#include <utility>

#include "pipeline/core/error.h"

namespace recon {
namespace {

using Cand = std::pair<double, int>;  // (d2, index), compared lexicographically

constexpr int kLeafSize = 8;

struct Node {
  int begin = 0, end = 0;  // range in the permutation
  int axis = -1;           // -1: leaf
  double split = 0;        // coordinate of the median point on `axis`
  int left = -1, right = -1;
};

class KdTree {
 public:
  explicit KdTree(const std::vector<Eigen::Vector3d>& p) : p_(p), perm_(p.size()) {
    std::iota(perm_.begin(), perm_.end(), 0);
    nodes_.reserve(2 * p.size() / kLeafSize + 2);
    Build(0, static_cast<int>(p.size()));
  }

  // The k best (d2, index) of points != self, ascending; `heap` is scratch.
  void Query(int self, int k, std::vector<Cand>* heap) const {
    heap->clear();
    Search(0, self, k, heap);
    std::sort_heap(heap->begin(), heap->end());
  }

 private:
  int Build(int begin, int end) {
    const int id = static_cast<int>(nodes_.size());
    nodes_.push_back(Node{begin, end});
    if (end - begin <= kLeafSize) return id;
    Eigen::Vector3d lo = p_[perm_[begin]], hi = lo;
    for (int i = begin + 1; i < end; ++i) {
      lo = lo.cwiseMin(p_[perm_[i]]);
      hi = hi.cwiseMax(p_[perm_[i]]);
    }
    int axis;
    (hi - lo).maxCoeff(&axis);
    const int mid = begin + (end - begin) / 2;
    std::nth_element(perm_.begin() + begin, perm_.begin() + mid, perm_.begin() + end,
                     [&](int a, int b) { return p_[a][axis] < p_[b][axis] || (p_[a][axis] == p_[b][axis] && a < b); });
    // Left holds coordinates <= split, right >= split.
    const double split = p_[perm_[mid]][axis];
    const int left = Build(begin, mid);
    const int right = Build(mid, end);
    Node& n = nodes_[id];
    n.axis = axis;
    n.split = split;
    n.left = left;
    n.right = right;
    return id;
  }

  void Offer(const Cand& c, int k, std::vector<Cand>* heap) const {
    if (static_cast<int>(heap->size()) < k) {
      heap->push_back(c);
      std::push_heap(heap->begin(), heap->end());
    } else if (c < heap->front()) {
      std::pop_heap(heap->begin(), heap->end());
      heap->back() = c;
      std::push_heap(heap->begin(), heap->end());
    }
  }

  void Search(int id, int self, int k, std::vector<Cand>* heap) const {
    const Node& n = nodes_[id];
    const Eigen::Vector3d& q = p_[self];
    if (n.axis < 0) {
      for (int i = n.begin; i < n.end; ++i) {
        const int b = perm_[i];
        if (b != self) Offer({(p_[b] - q).squaredNorm(), b}, k, heap);
      }
      return;
    }
    const double d = q[n.axis] - n.split;
    const int near = d <= 0 ? n.left : n.right, far = d <= 0 ? n.right : n.left;
    Search(near, self, k, heap);
    // Every point of the far side lies at least |d| away on this axis; equal distances may still
    // win on the index, hence the strict comparison.
    if (static_cast<int>(heap->size()) < k || d * d <= heap->front().first) Search(far, self, k, heap);
  }

  const std::vector<Eigen::Vector3d>& p_;
  std::vector<int> perm_;
  std::vector<Node> nodes_;
};

}  // namespace

void NearestNeighbours(const std::vector<Eigen::Vector3d>& points, int k, std::vector<int>* out) {
  const int n = static_cast<int>(points.size());
  RECON_CHECK(k >= 0 && (k == 0 || k <= n - 1));
  out->assign(size_t(n) * k, -1);
  if (k == 0) return;
  const KdTree tree(points);
  std::vector<Cand> heap;
  heap.reserve(k);
  for (int a = 0; a < n; ++a) {
    tree.Query(a, k, &heap);
    for (int m = 0; m < k; ++m) (*out)[size_t(a) * k + m] = heap[m].second;
  }
}

void NearestNeighboursBruteForce(const std::vector<Eigen::Vector3d>& points, int k, std::vector<int>* out) {
  const int n = static_cast<int>(points.size());
  RECON_CHECK(k >= 0 && (k == 0 || k <= n - 1));
  out->assign(size_t(n) * k, -1);
  std::vector<Cand> nn;
  for (int a = 0; a < n && k > 0; ++a) {
    nn.clear();
    for (int b = 0; b < n; ++b)
      if (b != a) nn.emplace_back((points[b] - points[a]).squaredNorm(), b);
    std::nth_element(nn.begin(), nn.begin() + (k - 1), nn.end());
    std::sort(nn.begin(), nn.begin() + k);
    for (int m = 0; m < k; ++m) (*out)[size_t(a) * k + m] = nn[m].second;
  }
}

}  // namespace recon
