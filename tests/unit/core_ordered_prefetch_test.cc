// OrderedPrefetch: items come out in index order, whatever the loader count and load times; an
// exception of load(i) reaches Take(i); no more than `depth` items are loaded ahead.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <stdexcept>
#include <string>
#include <thread>

#include "pipeline/core/ordered_prefetch.h"

namespace recon {
namespace {

TEST(CoreOrderedPrefetch, ItemsComeInOrderForAnyLoaderCount) {
  for (int loaders : {1, 2, 3}) {
    std::atomic<int> ahead_max{0}, taken{0};
    OrderedPrefetch<std::string> p(40, loaders, 4, [&](int i) {
      // Uneven load times, so later items often finish first.
      std::this_thread::sleep_for(std::chrono::microseconds((i * 7919) % 5 * 200));
      int a = i - taken.load(), m = ahead_max.load();
      while (a > m && !ahead_max.compare_exchange_weak(m, a)) {
      }
      return "item " + std::to_string(i);
    });
    for (int i = 0; i < 40; ++i) {
      EXPECT_EQ(p.Take(i), "item " + std::to_string(i)) << loaders << " loaders";
      taken = i + 1;
    }
    EXPECT_LE(ahead_max.load(), 4) << "loaded more than depth items ahead";
  }
}

TEST(CoreOrderedPrefetch, ExceptionOfALoadIsRethrownByItsTake) {
  OrderedPrefetch<int> p(5, 2, 2, [](int i) {
    if (i == 2) throw std::runtime_error("bad item 2");
    return 10 * i;
  });
  EXPECT_EQ(p.Take(0), 0);
  EXPECT_EQ(p.Take(1), 10);
  EXPECT_THROW(p.Take(2), std::runtime_error);
  EXPECT_EQ(p.Take(3), 30);
}

TEST(CoreOrderedPrefetch, DestroyedBeforeAllItemsAreTakenStopsTheLoaders) {
  std::atomic<int> loaded{0};
  {
    OrderedPrefetch<int> p(1000, 2, 3, [&](int i) {
      ++loaded;
      return i;
    });
    EXPECT_EQ(p.Take(0), 0);
  }
  EXPECT_LE(loaded.load(), 4) << "only the items within depth of the consumer are loaded";
}

}  // namespace
}  // namespace recon
