// Ordered prefetch: items 0..n-1 are produced by load(i) on background threads, at most `depth`
// items ahead of the consumer, and handed out strictly in index order by Take(i). The consumer
// works on item i while later items load, so I/O and decoding overlap the consumer's work; what
// the consumer sees (and in which order) does not depend on the number of loader threads.
//
// load(i) runs on one of `loaders` std::threads, which claim items in index order, or on the
// consumer's thread: Take(i) loads item i itself when no loader has claimed it yet (so a consumer
// never idles while loads are behind). load must be thread safe against itself for different i.
// An exception thrown by load(i) is rethrown by Take(i). Take must be called with i = 0, 1, 2, ...
// in order, each once. The destructor stops the loaders (items not yet taken are dropped) and
// joins them.
#pragma once

#include <algorithm>
#include <condition_variable>
#include <exception>
#include <functional>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

namespace recon {

template <class T> class OrderedPrefetch {
 public:
  OrderedPrefetch(int n, int loaders, int depth, std::function<T(int)> load)
      : n_(n), depth_(std::max(depth, loaders)), load_(std::move(load)), slots_(depth_) {
    for (int t = 0; t < std::max(1, loaders); ++t) threads_.emplace_back([this] { Run(); });
  }
  ~OrderedPrefetch() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    for (auto& th : threads_) th.join();
  }
  OrderedPrefetch(const OrderedPrefetch&) = delete;
  OrderedPrefetch& operator=(const OrderedPrefetch&) = delete;

  // Item i (blocks until it is loaded). Rethrows what load(i) threw.
  T Take(int i) {
    std::unique_lock<std::mutex> lock(mu_);
    if (next_ == i) {  // not claimed by a loader: load it here
      ++next_;
      taken_ = i + 1;
      lock.unlock();
      cv_.notify_all();
      return load_(i);
    }
    Slot& s = slots_[i % depth_];
    cv_.wait(lock, [&] { return s.index == i && s.ready; });
    std::exception_ptr error = s.error;
    std::optional<T> value = std::move(s.value);
    s.value.reset();
    s.error = nullptr;
    s.ready = false;
    taken_ = i + 1;  // frees slot i % depth_ for item i + depth_
    lock.unlock();
    cv_.notify_all();
    if (error) std::rethrow_exception(error);
    return std::move(*value);
  }

 private:
  struct Slot {
    int index = -1;
    bool ready = false;
    std::optional<T> value;
    std::exception_ptr error;
  };
  void Run() {
    while (true) {
      int i;
      {
        std::unique_lock<std::mutex> lock(mu_);
        cv_.wait(lock, [&] { return stop_ || next_ >= n_ || next_ < taken_ + depth_; });
        if (stop_ || next_ >= n_) return;
        i = next_++;
        slots_[i % depth_].index = i;
      }
      std::optional<T> value;
      std::exception_ptr error;
      try {
        value.emplace(load_(i));
      } catch (...) {
        error = std::current_exception();
      }
      {
        std::lock_guard<std::mutex> lock(mu_);
        Slot& s = slots_[i % depth_];
        s.value = std::move(value);
        s.error = error;
        s.ready = true;
      }
      cv_.notify_all();
    }
  }

  const int n_;
  const int depth_;
  std::function<T(int)> load_;
  std::vector<Slot> slots_;
  std::vector<std::thread> threads_;
  std::mutex mu_;
  std::condition_variable cv_;
  int taken_ = 0;  // items handed out so far
  int next_ = 0;   // first item not claimed by a loader or the consumer
  bool stop_ = false;
};

}  // namespace recon
