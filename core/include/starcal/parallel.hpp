#pragma once
// Runs independent work items on a few threads. Items are claimed in order; each writes only
// its own result slot, so the outcome does not depend on the thread count.
#include <algorithm>
#include <atomic>
#include <exception>
#include <functional>
#include <mutex>
#include <sched.h>
#include <thread>
#include <vector>

namespace starcal {

// The cores this process may run on: its CPU affinity (what taskset, Slurm or a container
// grants), not the machine's core count, so that a job confined to one core runs one thread.
inline int defaultThreadCount() {
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  if (sched_getaffinity(0, sizeof allowed, &allowed) == 0) return std::max(1, CPU_COUNT(&allowed));
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

// Calls work(i) for i in [0, count). The first exception thrown by any item is rethrown once the
// items in hand have ended; no item begins after it (what failed one, a full disk or a bug, would
// fail the rest as well).
inline void parallelFor(int count, int threads, const std::function<void(int)>& work) {
  threads = std::clamp(threads, 1, std::max(1, count));
  std::atomic<int> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto worker = [&] {
    for (int i = next++; i < count && !failed; i = next++) {
      try {
        work(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(failure_mutex);
        if (!failure) failure = std::current_exception();
        failed = true;
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& thread : pool) thread.join();
  if (failure) std::rethrow_exception(failure);
}

}  // namespace starcal
