// Tests of include/jointlimits/core/parallel.hpp: how many threads parallel_for uses, and that
// its chunks cover the range once.

#include "jointlimits/core/parallel.hpp"

#include <atomic>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

namespace {

namespace parallel = jointlimits::parallel;

// One thread per min_chunk indices, never more than the hardware threads, never more than asked.
TEST(Parallel, WorkersFollowTheChunksTheHardwareAndTheCap) {
  const unsigned hw = parallel::threads();
  EXPECT_GE(hw, 1U);
  EXPECT_EQ(parallel::workers(0, 64), 1U);
  EXPECT_EQ(parallel::workers(100, 64), 1U);
  EXPECT_EQ(parallel::workers(128, 64), std::min(hw, 2U));
  EXPECT_EQ(parallel::workers(1'000'000, 64), hw);
  EXPECT_EQ(parallel::workers(1'000'000, 64, 1), 1U);
  EXPECT_EQ(parallel::workers(1'000'000, 64, 1024), hw);  // a cap above the hardware is no more
  EXPECT_EQ(parallel::workers(1'000'000, 0), hw);         // min_chunk 0 counts as 1
}

// The chunks are disjoint, contiguous and cover [0, n), on as many distinct threads as
// workers() says; an exception from a chunk reaches the caller after every chunk ran.
TEST(Parallel, ChunksCoverTheRangeOnceAndErrorsReachTheCaller) {
  constexpr std::size_t n = 10'000;
  for (const unsigned cap : {0U, 1U, 2U, 1024U}) {
    std::vector<std::atomic<int>> seen(n);
    std::mutex m;
    std::set<std::thread::id> ids;
    std::vector<std::pair<std::size_t, std::size_t>> chunks;
    parallel::parallel_for(n, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) seen[i].fetch_add(1);
      const std::lock_guard<std::mutex> lock(m);
      ids.insert(std::this_thread::get_id());
      chunks.emplace_back(b, e);
    }, 64, cap);
    for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(seen[i].load(), 1) << i;
    EXPECT_EQ(chunks.size(), parallel::workers(n, 64, cap)) << cap;
    EXPECT_EQ(ids.size(), parallel::workers(n, 64, cap)) << cap;
  }
  std::atomic<int> ran{0};
  EXPECT_THROW(parallel::parallel_for(n, [&](std::size_t b, std::size_t) {
    ran.fetch_add(1);
    if (b == 0) throw std::runtime_error("first chunk");
  }, 64),
               std::runtime_error);
  EXPECT_EQ(static_cast<unsigned>(ran.load()), parallel::workers(n, 64));
}

}  // namespace
