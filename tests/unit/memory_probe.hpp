// Peak memory of one piece of work, measured in a forked child: the growth of its resident set's
// high-water mark (VmHWM, reset through /proc/self/clear_refs) while `work` runs. Counts every
// allocation, the HDF5 library's included. For the tests that a reader's memory stays bounded.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <string>

#include <vpr/core/error.hpp>

namespace vpr::test {

// Whether peak_growth measures what the code holds at once. Under AddressSanitizer freed blocks wait
// in its quarantine and every block carries redzones and shadow bytes, and ThreadSanitizer keeps
// shadow memory for every byte touched, so the resident set grows with all the bytes ever allocated:
// the tests check their bounds only in builds without them (make sanitize).
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
inline constexpr bool kMemoryMeasurable = false;
#else
inline constexpr bool kMemoryMeasurable = true;
#endif

struct MemoryProbe {
  enum class Outcome { returned, vpr_error, other_exception, crashed };
  Outcome outcome = Outcome::crashed;
  std::uint64_t peak_growth = 0;  // bytes
  std::string message;            // what() of the exception, if one was thrown
};

namespace detail {
inline std::uint64_t status_kib(const char* key) {
  std::ifstream in("/proc/self/status");
  std::string line;
  const std::size_t n = std::strlen(key);
  while (std::getline(in, line))
    if (line.compare(0, n, key) == 0) return std::stoull(line.substr(n + 1));
  return 0;
}
}  // namespace detail

inline MemoryProbe probe_memory(const std::function<void()>& work) {
  int fds[2];
  if (::pipe(fds) != 0) throw std::runtime_error("pipe failed");
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("fork failed");
  if (pid == 0) {
    ::close(fds[0]);
    { std::ofstream("/proc/self/clear_refs") << "5"; }  // VmHWM := VmRSS
    const std::uint64_t before = detail::status_kib("VmHWM:");
    char outcome = 'r';
    std::string message;
    try {
      work();
    } catch (const vpr::Error& e) {
      outcome = 'v';
      message = e.what();
    } catch (const std::exception& e) {
      outcome = 'o';
      message = e.what();
    }
    const std::uint64_t after = detail::status_kib("VmHWM:");
    const std::uint64_t growth = (after > before ? after - before : 0) * 1024;
    std::string report = std::string(1, outcome) + std::to_string(growth) + "\n" + message;
    std::size_t done = 0;
    while (done < report.size()) {
      const ssize_t w = ::write(fds[1], report.data() + done, report.size() - done);
      if (w <= 0) break;
      done += static_cast<std::size_t>(w);
    }
    ::_exit(0);
  }
  ::close(fds[1]);
  std::string report;
  char buf[4096];
  for (ssize_t r; (r = ::read(fds[0], buf, sizeof buf)) > 0;) report.append(buf, static_cast<std::size_t>(r));
  ::close(fds[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  MemoryProbe probe;
  if (report.empty() || !WIFEXITED(status)) return probe;
  probe.outcome = report[0] == 'r'   ? MemoryProbe::Outcome::returned
                  : report[0] == 'v' ? MemoryProbe::Outcome::vpr_error
                                     : MemoryProbe::Outcome::other_exception;
  const std::size_t nl = report.find('\n');
  probe.peak_growth = std::stoull(report.substr(1, nl - 1));
  probe.message = report.substr(nl + 1);
  return probe;
}

}  // namespace vpr::test
