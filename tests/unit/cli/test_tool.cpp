#include <catch2/catch.hpp>

#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <sstream>

#include <vpr/cli/tool.hpp>
#include <vpr/core/params.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/hamming.hpp>
#include <vpr/io/byte_io.hpp>

#include "testdata.hpp"

using namespace vpr;

namespace {
int run_with(std::vector<std::string> args, const std::function<void(cli::Tool&)>& body,
             cli::CommonOptions* seen = nullptr) {
  cli::Tool tool("vpr-test", "test tool");
  tool.add_output_options();
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  const int code = tool.run(static_cast<int>(argv.size()), argv.data(), [&] { body(tool); });
  if (seen) *seen = tool.common();
  return code;
}
}  // namespace

TEST_CASE("exit codes: 0 success and help, 1 failure, 2 usage; never CLI11's own", "[cli]") {
  auto nothing = [](cli::Tool&) {};
  CHECK(run_with({"vpr-test"}, nothing) == 0);
  CHECK(run_with({"vpr-test", "--help"}, nothing) == 0);
  CHECK(run_with({"vpr-test", "--version"}, nothing) == 0);
  CHECK(run_with({"vpr-test", "--no-such-option"}, nothing) == 2);
  CHECK(run_with({"vpr-test", "--threads", "many"}, nothing) == 2);
  CHECK(run_with({"vpr-test", "--progress", "sometimes"}, nothing) == 2);
  CHECK(run_with({"vpr-test"}, [](cli::Tool&) { throw FormatError("bad data"); }) == 1);
  CHECK(run_with({"vpr-test"}, [](cli::Tool&) { throw IoError("x: cannot open"); }) == 1);
  CHECK(run_with({"vpr-test"}, [](cli::Tool&) { throw UsageError("contradictory options"); }) == 2);
  CHECK(run_with({"vpr-test"}, [](cli::Tool&) { throw std::runtime_error("unexpected"); }) == 1);
}

TEST_CASE("common options are parsed into CommonOptions", "[cli]") {
  cli::CommonOptions seen;
  REQUIRE(run_with(
              {"vpr-test", "-o", "out.h5", "-t", "3", "--seed", "7", "-q", "-vv", "--progress", "never", "--no-history",
               "-f"},
              [](cli::Tool&) {}, &seen) == 0);
  CHECK(seen.output == "out.h5");
  CHECK(seen.threads == 3);
  CHECK(seen.seed == 7);
  CHECK(seen.quiet);
  CHECK(seen.verbose == 2);
  CHECK(seen.progress == "never");
  CHECK(seen.no_history);
  CHECK(seen.force);
}

TEST_CASE("output encoding follows -O, else the file name", "[cli]") {
  io::Encoding e{};
  auto grab = [&](cli::Tool& t) { e = t.output_encoding(); };
  run_with({"vpr-test", "-o", "x.h5"}, grab);
  CHECK(e == io::Encoding::hdf5);
  run_with({"vpr-test", "-o", "x.jsonl"}, grab);
  CHECK(e == io::Encoding::text);
  run_with({"vpr-test"}, grab);
  CHECK(e == io::Encoding::stream);
  run_with({"vpr-test", "-o", "x.h5", "-O", "stream"}, grab);
  CHECK(e == io::Encoding::stream);
  CHECK(run_with({"vpr-test", "-O", "xml"}, grab) == 2);
}

TEST_CASE("provenance records the program, argv and a UTC time; --no-history leaves it out", "[cli]") {
  Header h;
  run_with({"/usr/local/bin/vpr-test", "--seed", "3"}, [&](cli::Tool& t) { t.add_history(h, {{"k", 1}}); });
  REQUIRE(h.history.size() == 1);
  CHECK(h.history[0].program == "vpr-test");
  CHECK(h.history[0].argv == std::vector<std::string>{"vpr-test", "--seed", "3"});
  CHECK(h.history[0].time.size() == 20);
  CHECK(h.history[0].time.back() == 'Z');
  CHECK(h.history[0].details["k"] == 1);
  run_with({"vpr-test", "--no-history"}, [&](cli::Tool& t) { t.add_history(h); });
  CHECK(h.history.size() == 1);
}

TEST_CASE("the version names the Hamming kernel in use", "[cli]") {
  const std::string v = cli::Tool::version_text("vpr-test");
  CHECK_THAT(v, Catch::StartsWith("vpr-test (vpr-cues) "));
  CHECK_THAT(v, Catch::Contains(std::string("hamming kernel: ") + hamming::active().name));
}

TEST_CASE("threads: 0 means all cores", "[cli]") {
  unsigned n = 0;
  run_with({"vpr-test", "-t", "0"}, [&](cli::Tool& t) { n = t.threads(); });
  CHECK(n >= 1);
  run_with({"vpr-test", "-t", "5"}, [&](cli::Tool& t) { n = t.threads(); });
  CHECK(n == 5);
}

namespace {
// Runs a tool with one option of type T (and a CLI::Range check when `range`), capturing stderr;
// returns the exit code and leaves the parsed value in `value`.
template <class T>
int run_option(const std::string& text, T& value, std::string& err, bool range = false) {
  cli::Tool tool("vpr-test", "test tool");
  auto* opt = tool.app().add_option("--n", value, "a number");
  if (range) opt->check(CLI::Range(1, 200));
  std::string a0 = "vpr-test", a1 = "--n", a2 = text;
  std::vector<char*> argv{a0.data(), a1.data(), a2.data()};
  std::ostringstream captured;
  auto* old = std::cerr.rdbuf(captured.rdbuf());
  const int code = tool.run(3, argv.data(), [] {});
  std::cerr.rdbuf(old);
  err = captured.str();
  return code;
}
}  // namespace

TEST_CASE("numeric options: parse_number's rules for every option type, exit 2 naming the option", "[cli]") {
  std::string err;
  std::uint64_t u64 = 0;
  CHECK(run_option("-1", u64, err) == 2);
  CHECK_THAT(err, Catch::Contains("vpr-test: error: --n: -1: must not be negative"));
  CHECK(u64 == 0);
  CHECK(run_option("99999999999999999999", u64, err) == 2);
  CHECK_THAT(err, Catch::Contains("--n: 99999999999999999999: is out of range"));
  CHECK(run_option("0x10", u64, err) == 2);
  CHECK_THAT(err, Catch::Contains("--n: 0x10: is not a number"));
  CHECK(run_option("010", u64, err) == 0);
  CHECK(u64 == 10);  // decimal, not CLI11's octal 8
  CHECK(run_option("18446744073709551615", u64, err) == 0);
  CHECK(u64 == 18446744073709551615ULL);

  std::uint16_t u16 = 0;  // too large for the option's own type: CLI11's conversion refuses it
  CHECK(run_option("70000", u16, err) == 2);
  CHECK_THAT(err, Catch::Contains("--n: 70000: is out of range"));
  unsigned u32 = 0;
  CHECK(run_option("99999999999", u32, err) == 2);
  CHECK_THAT(err, Catch::Contains("--n: 99999999999: is out of range"));
  CHECK(run_option("-5", u32, err, true) == 2);  // with a validator, whose description joins the type name
  CHECK_THAT(err, Catch::Contains("--n: -5: must not be negative"));
  CHECK(run_option("042", u32, err, true) == 0);
  CHECK(u32 == 42);

  int i = 0;
  CHECK(run_option("-7", i, err) == 0);
  CHECK(i == -7);
  CHECK(run_option("1e3", i, err) == 2);
  CHECK_THAT(err, Catch::Contains("--n: 1e3: is not an integer"));
  double d = 0;
  CHECK(run_option("1e-3", d, err) == 0);
  CHECK(d == 0.001);
  CHECK(run_option("inf", d, err) == 2);
  CHECK_THAT(err, Catch::Contains("--n: inf: is not a finite number"));
}

TEST_CASE("the seed option takes 0 to 2^53-1, a larger seed is a usage error stating the range", "[cli]") {
  cli::CommonOptions seen;
  CHECK(run_with({"vpr-test", "--seed", "9007199254740991"}, [](cli::Tool&) {}, &seen) == 0);
  CHECK(seen.seed == vpr::kMaxSeed);
  std::ostringstream captured;
  auto* old = std::cerr.rdbuf(captured.rdbuf());
  const int big = run_with({"vpr-test", "--seed", "9007199254740992"}, [](cli::Tool&) {});
  const int huge = run_with({"vpr-test", "--seed", "18446744073709551615"}, [](cli::Tool&) {});
  std::cerr.rdbuf(old);
  CHECK(big == 2);
  CHECK(huge == 2);
  CHECK_THAT(captured.str(), Catch::Contains("--seed: 9007199254740992: is out of range: a seed is 0 to 2^53-1 = "
                                             "9007199254740991"));
  CHECK_THAT(captured.str(), Catch::Contains("--seed: 18446744073709551615: is out of range"));
}

TEST_CASE("threads: -t beyond 4 per core is capped, with one warning", "[cli]") {
  cli::CommonOptions seen;
  unsigned threads = 0;
  const std::string many = std::to_string(cli::Tool::kThreadsPerCore * cli::Tool::cores() + 1);
  REQUIRE(run_with(
              {"vpr-test", "-t", many}, [&](cli::Tool& t) { threads = t.threads(); }, &seen) == 0);
  CHECK(threads == cli::Tool::kThreadsPerCore * cli::Tool::cores());
  CHECK(seen.threads == threads);
  const std::string most = std::to_string(cli::Tool::kThreadsPerCore * cli::Tool::cores());
  REQUIRE(run_with({"vpr-test", "-t", most}, [&](cli::Tool& t) { threads = t.threads(); }) == 0);
  CHECK(std::to_string(threads) == most);
}

namespace {
// Runs a tool in a child process whose body makes a temporary file and an output set (a folder with
// a file), then does `end` (a signal, a crash); returns the child's wait status.
int child_status(const std::string& dir, const std::function<void()>& end) {
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    const rlimit no_core{0, 0};
    ::setrlimit(RLIMIT_CORE, &no_core);
    for (const int sig : {SIGSEGV, SIGABRT}) std::signal(sig, SIG_DFL);  // not the test framework's report
    run_with({"vpr-test"}, [&](cli::Tool&) {
      io::AtomicFile file(dir + "/out.bin");
      io::OutputSet set;
      set.create_folder(dir + "/made/deeper");
      set.write(dir + "/made/deeper/map.png", "x");
      end();
    });
    ::_exit(0);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  return status;
}
}  // namespace

TEST_CASE("a termination signal removes the temporaries and folders, then ends the tool by that signal",
          "[cli][signals]") {
  for (const int sig : {SIGINT, SIGTERM}) {
    test::TempDir dir;
    const int status = child_status(dir.path().string(), [sig] {
      ::kill(::getpid(), sig);
      ::pause();  // the signal thread ends the process
    });
    CHECK(WIFSIGNALED(status));
    CHECK(WTERMSIG(status) == sig);
    CHECK(std::filesystem::is_empty(dir.path()));
  }
}

TEST_CASE("a crash removes the temporaries and folders and stays a crash", "[cli][signals]") {
  for (const int sig : {SIGSEGV, SIGABRT}) {
    test::TempDir dir;
    const int status = child_status(dir.path().string(), [sig] {
      if (sig == SIGABRT) std::abort();
      // A store into a page mapped without access: a real fault (the kernel's SIGSEGV, SEGV_ACCERR)
      // through a valid pointer, so that no compiler trap and no UBSan null check stands in for it.
      void* page = ::mmap(nullptr, 4096, PROT_NONE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
      if (page == MAP_FAILED) ::_exit(3);
      *static_cast<volatile int*>(page) = 1;
    });
    CHECK(WIFSIGNALED(status));
    CHECK(WTERMSIG(status) == sig);
    CHECK(std::filesystem::is_empty(dir.path()));
  }
}
