#pragma once
/// @file
/// A minimal parallel loop over an index range, on the hardware threads or fewer.

#include <algorithm>
#include <cstddef>
#include <exception>
#include <mutex>
#include <system_error>
#include <thread>
#include <vector>

namespace jointlimits::parallel {

/// The hardware threads: std::thread::hardware_concurrency(), at least 1.
[[nodiscard]] inline unsigned threads() { return std::max(1u, std::thread::hardware_concurrency()); }

/// The threads parallel_for(n, body, min_chunk, max_threads) runs on: one per min_chunk indices,
/// at most threads() (the hardware threads), and at most max_threads when it is not 0; at least 1.
[[nodiscard]] inline unsigned workers(std::size_t n, std::size_t min_chunk = 4096, unsigned max_threads = 0) {
  const unsigned cap = max_threads == 0 ? threads() : std::min(max_threads, threads());
  return static_cast<unsigned>(std::min<std::size_t>(cap, std::max<std::size_t>(1, n / std::max<std::size_t>(1, min_chunk))));
}

/// Calls body(begin, end) on disjoint contiguous chunks covering [0, n), on workers(n, min_chunk,
/// max_threads) threads; runs inline when that is 1. A chunk whose thread cannot be started
/// (std::system_error) runs inline on the calling thread instead. The first exception thrown by a
/// chunk is rethrown here after every thread has finished.
template <typename Body>
void parallel_for(std::size_t n, Body&& body, std::size_t min_chunk = 4096, unsigned max_threads = 0) {
  const std::size_t count = workers(n, min_chunk, max_threads);
  if (count <= 1) {
    if (n > 0) body(std::size_t{0}, n);
    return;
  }
  std::exception_ptr error;
  std::mutex m;
  auto run = [&](std::size_t b, std::size_t e) {
    try {
      body(b, e);
    } catch (...) {
      std::lock_guard<std::mutex> lock(m);
      if (!error) error = std::current_exception();
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(count);
  for (std::size_t w = 0; w < count; ++w) {
    const std::size_t b = n * w / count;
    const std::size_t e = n * (w + 1) / count;
    try {
      pool.emplace_back(run, b, e);
    } catch (const std::system_error&) {
      run(b, e);  // no thread to be had: this chunk here
    }
  }
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace jointlimits::parallel
