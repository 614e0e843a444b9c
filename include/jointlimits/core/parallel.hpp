#pragma once
/// @file
/// A minimal parallel loop over an index range on every hardware thread.

#include <algorithm>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace jointlimits::parallel {

/// Threads used by parallel_for: std::thread::hardware_concurrency(), at least 1.
[[nodiscard]] inline unsigned threads() { return std::max(1u, std::thread::hardware_concurrency()); }

/// Calls body(begin, end) on disjoint contiguous chunks covering [0, n), on up to threads()
/// threads (up to max_threads when it is not 0); runs inline when n < min_chunk·2 or one thread
/// is available. The first exception thrown by a chunk is rethrown here after every thread has
/// finished.
template <typename Body>
void parallel_for(std::size_t n, Body&& body, std::size_t min_chunk = 4096, unsigned max_threads = 0) {
  const unsigned available = max_threads == 0 ? threads() : max_threads;
  const std::size_t workers = std::min<std::size_t>(available, std::max<std::size_t>(1, n / std::max<std::size_t>(1, min_chunk)));
  if (workers <= 1) {
    if (n > 0) body(std::size_t{0}, n);
    return;
  }
  std::exception_ptr error;
  std::mutex m;
  std::vector<std::thread> pool;
  pool.reserve(workers);
  for (std::size_t w = 0; w < workers; ++w) {
    const std::size_t b = n * w / workers;
    const std::size_t e = n * (w + 1) / workers;
    pool.emplace_back([&, b, e]() {
      try {
        body(b, e);
      } catch (...) {
        std::lock_guard<std::mutex> lock(m);
        if (!error) error = std::current_exception();
      }
    });
  }
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace jointlimits::parallel
