// Parallel loops: an order-preserving map for streaming tools (items processed by worker threads and
// consumed strictly in input order, a bounded number in flight) and a plain parallel for.
//
// Every thread of the library starts through start_worker(): a thread the system refuses (too many
// threads for the process or user, no memory for its stack) is a vpr::Error naming how many were
// asked for, after the workers already started have been stopped and joined, so the failure
// unwinds like any other (a tool's temporary output file is removed) instead of std::terminate.
#pragma once

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include <vpr/core/error.hpp>

namespace vpr {

// Appends a thread running f(args...) to pool; throws vpr::Error if the system cannot start it
// (`k` of `count`: for the message). The caller stops and joins the threads already in pool.
template <class F, class... Args>
void start_worker(std::vector<std::thread>& pool, std::size_t k, std::size_t count, F&& f, Args&&... args) {
  try {
    pool.emplace_back(std::forward<F>(f), std::forward<Args>(args)...);
  } catch (const std::system_error& e) {
    throw Error("cannot start worker thread " + std::to_string(k + 1) + " of " + std::to_string(count) + " (" +
                e.what() + "); use fewer threads");
  }
}

// Calls produce(i) for i in [0, n) on `threads` workers and consume(i, result) on the calling thread
// in increasing i. At most `window` items are being made or wait to be consumed, besides the one
// consume() is handed (0 = 4 x threads). An exception from
// produce(i) is rethrown from this function when item i's turn to be consumed comes, so the error
// reported is the first in input order whatever the thread timing; an exception from consume stops
// the workers and is rethrown. With threads <= 1 everything runs on the calling thread.
template <class T>
void parallel_ordered(std::size_t n, unsigned threads, std::size_t window, const std::function<T(std::size_t)>& produce,
                      const std::function<void(std::size_t, T&&)>& consume) {
  if (threads <= 1 || n <= 1) {
    for (std::size_t i = 0; i < n; ++i) consume(i, produce(i));
    return;
  }
  if (window == 0) window = 4 * std::size_t{threads};
  struct Slot {
    std::optional<T> value;
    std::exception_ptr error;
    bool ready = false;
  };
  std::mutex mutex;
  std::condition_variable produced, consumed;
  std::deque<Slot> slots;  // slots[k] is item (base + k)
  std::size_t base = 0, next = 0;
  bool stop = false;

  auto worker = [&] {
    for (;;) {
      std::size_t i;
      {
        std::unique_lock lock(mutex);
        consumed.wait(lock, [&] { return stop || next >= n || next < base + window; });
        if (stop || next >= n) return;
        i = next++;
        slots.emplace_back();
      }
      Slot result;
      try {
        result.value.emplace(produce(i));
      } catch (...) {
        result.error = std::current_exception();
      }
      {
        std::lock_guard lock(mutex);
        Slot& slot = slots[i - base];
        slot.value = std::move(result.value);
        slot.error = result.error;
        slot.ready = true;
      }
      produced.notify_all();
    }
  };
  std::vector<std::thread> pool;
  const unsigned count = static_cast<unsigned>(std::min<std::size_t>(threads, n));
  pool.reserve(count);
  auto shutdown = [&] {
    {
      std::lock_guard lock(mutex);
      stop = true;
    }
    consumed.notify_all();
    for (auto& t : pool) t.join();
  };
  try {
    for (unsigned t = 0; t < count; ++t) start_worker(pool, t, count, worker);
    for (std::size_t i = 0; i < n; ++i) {
      Slot slot;
      {
        std::unique_lock lock(mutex);
        produced.wait(lock, [&] { return !slots.empty() && slots.front().ready; });
        slot = std::move(slots.front());
        slots.pop_front();
        ++base;
      }
      consumed.notify_all();
      if (slot.error) std::rethrow_exception(slot.error);
      consume(i, std::move(*slot.value));
    }
  } catch (...) {
    shutdown();
    throw;
  }
  shutdown();
}

// parallel_ordered for an input of unknown length, such as a stream. read(item) fills the next item
// and returns false at the end of the input; it is called on the worker threads, one call at a time
// and in input order, so it may block (a pipe that has nothing yet) while earlier items are worked on
// and consumed. work(item) runs on the workers in parallel; consume(item) runs on the calling thread
// in input order, as soon as the item and all before it are done, so output streams item by item.
// An exception from read or work is rethrown when that item's turn comes, after every earlier item
// was consumed; after the end or an error of read, read is not called again. An exception from
// consume is rethrown once the workers have stopped, which waits for a read in progress to return.
// With threads <= 1 everything runs on the calling thread.
template <class T>
void parallel_ordered_stream(unsigned threads, const std::function<bool(T&)>& read, const std::function<void(T&)>& work,
                             const std::function<void(T&&)>& consume) {
  if (threads <= 1) {
    for (T item; read(item); item = T()) {
      work(item);
      consume(std::move(item));
    }
    return;
  }
  struct Item {
    T value;
    bool present = false;
  };
  std::mutex mutex;
  std::condition_variable turn;
  std::uint64_t ticket = 0;  // the item whose turn it is to be read
  bool exhausted = false;
  // parallel_ordered needs a count up front: the stream goes in chunks, the first absent item ends it.
  const std::size_t chunk = 16 * std::size_t{threads};
  for (std::uint64_t base = 0;; base += chunk) {
    bool ended = false;
    parallel_ordered<Item>(
        chunk, threads, 0,
        [&](std::size_t k) -> Item {
          Item item;
          {
            std::unique_lock lock(mutex);
            turn.wait(lock, [&] { return ticket == base + k; });
            try {
              item.present = !exhausted && read(item.value);
            } catch (...) {
              exhausted = true;
              ++ticket;
              turn.notify_all();
              throw;
            }
            exhausted = exhausted || !item.present;
            ++ticket;
          }
          turn.notify_all();
          if (item.present) work(item.value);
          return item;
        },
        [&](std::size_t, Item&& item) {
          if (item.present) {
            consume(std::move(item.value));
          } else {
            ended = true;
          }
        });
    if (ended) break;
  }
}

// Calls body(i, worker) for every i in [0, n) on min(threads, n) threads (worker in [0, threads)), taking
// items in increasing order from a shared counter, so uneven items balance. The first exception
// thrown by a body stops the remaining items and is rethrown. With threads <= 1 everything runs on
// the calling thread, as worker 0.
inline void parallel_for(std::size_t n, unsigned threads, const std::function<void(std::size_t, unsigned)>& body) {
  if (threads <= 1 || n <= 1) {
    for (std::size_t i = 0; i < n; ++i) body(i, 0);
    return;
  }
  std::atomic<std::size_t> next{0};
  std::mutex mutex;
  std::exception_ptr error;
  auto worker = [&](unsigned w) {
    for (std::size_t i; (i = next.fetch_add(1)) < n;) {
      try {
        body(i, w);
      } catch (...) {
        std::lock_guard lock(mutex);
        if (!error) error = std::current_exception();
        next.store(n);
      }
    }
  };
  const auto count = static_cast<unsigned>(std::min<std::size_t>(threads, n));
  std::vector<std::thread> pool;
  pool.reserve(count - 1);
  try {
    for (unsigned w = 1; w < count; ++w) start_worker(pool, w, count, worker, w);
  } catch (...) {
    next.store(n);  // the started workers take no further item
    for (auto& t : pool) t.join();
    throw;
  }
  worker(0);
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace vpr
