#include <catch2/catch.hpp>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <stdexcept>
#include <thread>

#include <vpr/core/parallel.hpp>

using vpr::parallel_ordered;

TEST_CASE("results are consumed in input order whatever the thread count", "[parallel]") {
  for (unsigned threads : {1u, 2u, 3u, 8u}) {
    std::vector<std::size_t> seen;
    parallel_ordered<std::size_t>(
        200, threads, 0,
        [](std::size_t i) {
          // Later items finish first now and then.
          if (i % 7 == 0) std::this_thread::sleep_for(std::chrono::microseconds(200));
          return i * i;
        },
        [&](std::size_t i, std::size_t&& v) {
          CHECK(v == i * i);
          seen.push_back(i);
        });
    REQUIRE(seen.size() == 200);
    for (std::size_t i = 0; i < seen.size(); ++i) CHECK(seen[i] == i);
  }
}

TEST_CASE("no more than `window` items wait beside the one being consumed", "[parallel]") {
  std::atomic<int> in_flight{0}, worst{0};
  parallel_ordered<int>(
      100, 4, 6,
      [&](std::size_t) {
        const int now = ++in_flight;
        int w = worst.load();
        while (now > w && !worst.compare_exchange_weak(w, now)) {
        }
        std::this_thread::sleep_for(std::chrono::microseconds(100));
        return 0;
      },
      [&](std::size_t, int&&) {
        --in_flight;
        std::this_thread::sleep_for(std::chrono::microseconds(300));  // a slow consumer
      });
  // `window` items waiting or being made, plus the one consume() holds.
  CHECK(worst.load() <= 6 + 1);
  CHECK(worst.load() >= 2);
}

TEST_CASE("the first failing item in input order is the error reported", "[parallel]") {
  for (unsigned threads : {1u, 2u, 4u}) {
    std::size_t consumed = 0;
    try {
      parallel_ordered<int>(
          50, threads, 0,
          [](std::size_t i) -> int {
            if (i == 30) throw std::runtime_error("item 30");
            if (i == 10) {
              // Fails later in time than item 30 may, but comes first in order.
              std::this_thread::sleep_for(std::chrono::milliseconds(5));
              throw std::runtime_error("item 10");
            }
            return 0;
          },
          [&](std::size_t, int&&) { ++consumed; });
      FAIL("no exception");
    } catch (const std::runtime_error& e) {
      CHECK(std::string(e.what()) == "item 10");
    }
    CHECK(consumed == 10);
  }
}

TEST_CASE("an error in the consumer stops the workers and propagates", "[parallel]") {
  std::atomic<std::size_t> produced{0};
  CHECK_THROWS_WITH(parallel_ordered<int>(
                        10000, 2, 4,
                        [&](std::size_t) {
                          ++produced;
                          return 0;
                        },
                        [&](std::size_t i, int&&) {
                          if (i == 5) throw std::runtime_error("disk full");
                        }),
                    "disk full");
  CHECK(produced.load() < 100);
}

TEST_CASE("a stream of unknown length is read in order, worked in parallel and consumed in order", "[parallel]") {
  using vpr::parallel_ordered_stream;
  // Lengths around the internal chunk (16 x threads) and far beyond it.
  for (unsigned threads : {1u, 2u, 3u, 8u}) {
    for (std::size_t n :
         {std::size_t{0}, std::size_t{1}, std::size_t{16} * threads, std::size_t{16} * threads + 1, std::size_t{500}}) {
      std::size_t next = 0, reads = 0;
      std::atomic<int> reading{0};
      std::atomic<bool> overlapped{false};  // Catch's CHECK is not for worker threads
      std::vector<std::size_t> seen;
      parallel_ordered_stream<std::pair<std::size_t, std::size_t>>(
          threads,
          [&](std::pair<std::size_t, std::size_t>& item) {
            if (++reading != 1) overlapped = true;  // one read at a time
            ++reads;
            const bool more = next < n;
            if (more) item.first = next++;
            --reading;
            return more;
          },
          [](std::pair<std::size_t, std::size_t>& item) {
            if (item.first % 7 == 0) std::this_thread::sleep_for(std::chrono::microseconds(100));
            item.second = item.first * item.first;
          },
          [&](std::pair<std::size_t, std::size_t>&& item) {
            CHECK(item.second == item.first * item.first);
            seen.push_back(item.first);
          });
      INFO("threads " << threads << ", n " << n);
      CHECK_FALSE(overlapped.load());
      REQUIRE(seen.size() == n);
      for (std::size_t i = 0; i < n; ++i) CHECK(seen[i] == i);
      CHECK(reads == n + 1);  // nothing is read after the end
    }
  }
}

TEST_CASE("a stream's items are consumed while the next read blocks", "[parallel]") {
  // The read of item 1 returns only once item 0 was consumed, as a pipe whose writer waits for the
  // answer to its first query before it sends the second (a deadlock if consume waited for reads).
  std::mutex m;
  std::condition_variable cv;
  bool first_consumed = false;
  std::size_t next = 0;
  std::vector<int> seen;
  vpr::parallel_ordered_stream<int>(
      2,
      [&](int& item) {
        if (next == 1) {
          std::unique_lock lock(m);
          if (!cv.wait_for(lock, std::chrono::seconds(10), [&] { return first_consumed; }))
            throw std::runtime_error("item 0 was not consumed while item 1 was being read");
        }
        if (next == 3) return false;
        item = static_cast<int>(next++);
        return true;
      },
      [](int&) {},
      [&](int&& item) {
        seen.push_back(item);
        std::lock_guard lock(m);
        first_consumed = true;
        cv.notify_all();
      });
  CHECK(seen == std::vector<int>{0, 1, 2});
}

TEST_CASE("a stream's read and work errors come in input order, after the items before them", "[parallel]") {
  for (unsigned threads : {1u, 2u, 4u}) {
    std::size_t next = 0, consumed = 0;
    bool read_after_error = false;
    // Items 0..39, then a read error.
    const std::function<bool(std::size_t&)> read = [&](std::size_t& item) {
      if (next > 40) read_after_error = true;
      if (next == 40) {
        ++next;
        throw std::runtime_error("truncated at 40");
      }
      item = next++;
      return true;
    };
    const std::function<void(std::size_t &&)> consume = [&](std::size_t&&) { ++consumed; };
    INFO("threads " << threads);
    CHECK_THROWS_WITH(vpr::parallel_ordered_stream<std::size_t>(
                          threads, read,
                          [](std::size_t& item) {
                            if (item == 25) throw std::runtime_error("bad item 25");
                          },
                          consume),
                      "bad item 25");
    CHECK(consumed == 25);
    next = consumed = 0;
    CHECK_THROWS_WITH(vpr::parallel_ordered_stream<std::size_t>(
                          threads, read, [](std::size_t&) {}, consume),
                      "truncated at 40");
    CHECK(consumed == 40);
    CHECK_FALSE(read_after_error);
  }
}
