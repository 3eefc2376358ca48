#include <vpr/cli/tool.hpp>

#include <pthread.h>
#include <signal.h>
#include <unistd.h>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include <csignal>
#include <cstdio>
#include <iostream>
#include <mutex>
#include <thread>
#include <type_traits>

#include <vpr/core/error.hpp>
#include <vpr/core/hamming.hpp>
#include <vpr/core/number.hpp>
#include <vpr/core/params.hpp>
#include <vpr/core/utc_time.hpp>
#include <vpr/core/version.hpp>
#include <vpr/io/byte_io.hpp>

namespace vpr::cli {

namespace {

// Signals. A termination signal (SIGINT, SIGTERM, SIGHUP, SIGQUIT) is blocked in every thread of
// the tool and taken by one thread of its own (sigwait), which is ordinary code, not a handler: it
// waits for the registry of temporaries (a commit's rename loop holds it, so the signal takes effect
// before the first rename or after the last), removes every registered temporary file and folder,
// keeps the registry locked, and ends the process by the same signal with its default action. A
// thread that started before the mask (a library's) and so receives such a signal only forwards it
// to that thread. A crash signal (SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT) runs in the thread that
// crashed: its handler removes the temporaries with async-signal-safe calls only, then hands the
// signal to the action that was there before (a sanitizer's report, else the default: the crash
// stays a crash, with its exit status and core file).
constexpr int kTermination[] = {SIGINT, SIGTERM, SIGHUP, SIGQUIT};
constexpr int kCrash[] = {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT};

sigset_t termination_set() {
  sigset_t set;
  sigemptyset(&set);
  for (int sig : kTermination) sigaddset(&set, sig);
  return set;
}

pthread_t signal_thread;
struct sigaction previous_crash_action[NSIG];

[[noreturn]] void take_termination_signals() {
  const sigset_t set = termination_set();
  int sig = 0;
  while (sigwait(&set, &sig) != 0) {
  }
  io::remove_registered_temporaries(true);
  std::signal(sig, SIG_DFL);
  sigset_t one;
  sigemptyset(&one);
  sigaddset(&one, sig);
  pthread_sigmask(SIG_UNBLOCK, &one, nullptr);
  std::raise(sig);  // ends the process (SIGQUIT with a core file)
  std::_Exit(128 + sig);
}

extern "C" void forward_termination_signal(int sig) { pthread_kill(signal_thread, sig); }

extern "C" void remove_temporaries_and_crash(int sig, siginfo_t* info, void*) {
  io::remove_registered_temporaries_after_crash();
  sigaction(sig, &previous_crash_action[sig], nullptr);
  // A fault (si_code > 0, from the kernel) comes again when the instruction reruns; a sent one
  // (abort(), kill) is sent again.
  if (info == nullptr || info->si_code <= 0) std::raise(sig);
}

// A child of fork() (the HDF5 reader's checking process) has no signal thread: it takes the
// termination signals by their default action, and a crash of it removes nothing of its parent's.
extern "C" void reset_signals_in_child() {
  for (int sig : kTermination) std::signal(sig, SIG_DFL);
  for (int sig : kCrash) sigaction(sig, &previous_crash_action[sig], nullptr);
  const sigset_t set = termination_set();
  pthread_sigmask(SIG_UNBLOCK, &set, nullptr);
}

void install_signal_handlers() {
  // Blocked here, before the tool starts its own threads, which inherit the mask.
  const sigset_t set = termination_set();
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  // Once per process: a child of fork() that runs a tool (a test's) has no signal thread of its
  // parent's and gets its own.
  static std::mutex installing;
  static pid_t installed_in = 0;
  const std::lock_guard lock(installing);
  if (installed_in != ::getpid()) {
    installed_in = ::getpid();
    // The crash handler's own stack (of this thread, the tool's main one), so that a stack overflow
    // still removes the temporaries.
    static char crash_stack[1 << 16];
    stack_t alt{};
    alt.ss_sp = crash_stack;
    alt.ss_size = sizeof crash_stack;
    sigaltstack(&alt, nullptr);
    std::thread taker(take_termination_signals);
    signal_thread = taker.native_handle();
    taker.detach();
    struct sigaction forward {};
    forward.sa_handler = forward_termination_signal;
    forward.sa_flags = SA_RESTART;
    sigemptyset(&forward.sa_mask);
    for (int sig : kTermination) sigaction(sig, &forward, nullptr);
    struct sigaction crash {};
    crash.sa_sigaction = remove_temporaries_and_crash;
    crash.sa_flags = SA_SIGINFO | SA_ONSTACK;
    sigemptyset(&crash.sa_mask);
    for (int sig : kCrash) sigaction(sig, &crash, &previous_crash_action[sig]);
    static std::once_flag atfork;
    std::call_once(atfork, [] { pthread_atfork(nullptr, nullptr, reset_signals_in_child); });
  }
  // A closed downstream (`| head`) ends the tool quietly, even if the parent ignored SIGPIPE.
  std::signal(SIGPIPE, SIG_DFL);
  // Past a file size limit (`ulimit -f`) write() then fails with EFBIG, which is reported naming the
  // file and leaves no partial output; SIGXFSZ's default would kill the tool and keep the temporary.
  std::signal(SIGXFSZ, SIG_IGN);
}

// glibc unmaps large blocks on free and trims the heap eagerly by default, so tools that make
// and drop image-sized buffers per image page-fault them in again every time (A-KAZE extraction ran
// 2.5x slower). Keep up to 64 MiB blocks on the heap and trim only past 256 MiB.
void tune_allocator() {
#if defined(__GLIBC__)
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
#endif
}

std::string format_duration(double seconds) {
  const auto s = static_cast<long long>(seconds + 0.5);
  char buf[32];
  if (s >= 3600)
    std::snprintf(buf, sizeof buf, "%lld:%02lld:%02lld", s / 3600, (s / 60) % 60, s % 60);
  else
    std::snprintf(buf, sizeof buf, "%lld:%02lld", s / 60, s % 60);
  return buf;
}

// CLI11 2.1 reads an unsigned option with strtoull in base 0: "-1" wraps to 2^64-1, "010" is
// octal 8, "0x10" is 16. Every numeric option (CLI11's type names UINT, INT, FLOAT) of every
// tool goes through vpr::parse_number instead: decimal digits, no '-' for an unsigned option, finite
// reals; the value reaches CLI11's conversion rewritten in canonical decimal (so "010" stays ten), and
// a value that is too large for the option's own type fails that conversion (see numeric_range_error).
// A CLI11 validator that rewrites a value as T in canonical decimal, or refuses it with
// number_problem's reason; CLI11 prefixes the option's name ("--every: -1: must not be negative").
template <class T>
CLI::Validator canonical_number() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        const auto v = parse_number<T>(text);
        if (!v) return text + ": " + number_problem<T>(text);
        if constexpr (std::is_integral_v<T>) text = std::to_string(*v);  // "010" is ten, not octal 8
        return {};
      },
      "");
}

// CLI11's type name of an option's value ("UINT"), without the descriptions of its validators
// (get_type_name gives "UINT:INT in [1 - 256]" for an option with a CLI::Range check).
std::string value_type(const CLI::Option& opt) {
  const std::string type = opt.get_type_name();
  return type.substr(0, type.find(':'));
}

void check_numeric_options(CLI::App& app) {
  for (CLI::Option* opt : app.get_options()) {
    if (opt->get_expected_min() == 0) continue;  // flags (-v counts) take no value
    const std::string type = value_type(*opt);
    if (type == "UINT") opt->transform(canonical_number<std::uint64_t>());
    if (type == "INT") opt->transform(canonical_number<std::int64_t>());
    if (type == "FLOAT") opt->transform(canonical_number<double>());
  }
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) check_numeric_options(*sub);
}

// A value that passed check_numeric_options but not CLI11's conversion is too large for the
// option's type (`-t 99999999999` for an unsigned int): "--threads: 99999999999: is out of range".
std::optional<std::string> numeric_range_error(CLI::App& app, const CLI::ConversionError& e) {
  const std::string what = e.what();
  for (CLI::Option* opt : app.get_options()) {
    const std::string type = value_type(*opt);
    if (type != "UINT" && type != "INT") continue;
    const std::string prefix = "Could not convert: " + opt->get_name() + " = ";
    if (what.rfind(prefix, 0) == 0) return opt->get_name() + ": " + what.substr(prefix.size()) + ": is out of range";
  }
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; }))
    if (auto m = numeric_range_error(*sub, e)) return m;
  return std::nullopt;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// ProgressBar

ProgressBar::ProgressBar(bool enabled, std::string label, std::string unit)
    : enabled_(enabled),
      label_(std::move(label)),
      unit_(std::move(unit)),
      start_(std::chrono::steady_clock::now()),
      last_(start_) {}

ProgressBar::~ProgressBar() {
  if (drawn_) std::fputc('\n', stderr);
}

void ProgressBar::update(std::uint64_t done, std::optional<std::uint64_t> total) {
  done_ = done;
  total_ = total;
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  if (drawn_ && now - last_ < std::chrono::milliseconds(100)) return;
  last_ = now;
  draw(done, total, false);
}

void ProgressBar::finish() {
  if (!enabled_) return;
  draw(done_, total_, true);
  std::fputc('\n', stderr);
  drawn_ = false;
}

ProgressFn ProgressBar::callback() {
  return [this](std::uint64_t done, std::optional<std::uint64_t> total) { update(done, total); };
}

void ProgressBar::draw(std::uint64_t done, std::optional<std::uint64_t> total, bool final) {
  const double elapsed = seconds_since(start_);
  const double rate = elapsed > 0 ? static_cast<double>(done) / elapsed : 0.0;
  std::string line = "\r\033[K" + label_ + "  " + std::to_string(done);
  if (total) line += "/" + std::to_string(*total);
  char buf[64];
  std::snprintf(buf, sizeof buf, " %s  %.1f %s/s", unit_.c_str(), rate, unit_.c_str());
  line += buf;
  if (total && *total > 0) {
    std::snprintf(buf, sizeof buf, "  %3.0f%%", 100.0 * static_cast<double>(done) / static_cast<double>(*total));
    line += buf;
    if (!final && rate > 0 && done < *total)
      line += "  ETA " + format_duration(static_cast<double>(*total - done) / rate);
  }
  if (final) line += "  in " + format_duration(elapsed);
  std::fputs(line.c_str(), stderr);
  std::fflush(stderr);
  drawn_ = !final;
}

// ---------------------------------------------------------------------------------------------
// Tool

Tool::Tool(std::string name, std::string description) : name_(std::move(name)), app_(std::move(description), name_) {
  app_.set_version_flag(
      "--version", [n = name_] { return version_text(n); },
      "print the version and the Hamming kernel in use, then exit");
  app_.set_help_flag("-h,--help", "print this help, then exit");
}

void Tool::add_common_options() {
  // Added last, so that --help lists the tool's own options first.
  const std::string group = "Common options";
  app_.add_option("-t,--threads", common_.threads, "worker threads (0 = all cores)")
      ->capture_default_str()
      ->group(group);
  // The seed is stored in JSON metadata (index parameters, rankings, provenance), where integers past
  // 2^53 lose digits in many readers (JavaScript, any reader of doubles): one range for every tool.
  app_.add_option("--seed", common_.seed,
                  "seed of every random choice, 0 to 2^53-1 = " + std::to_string(kMaxSeed) + " (same seed, same output)")
      ->check(CLI::Validator(
          [](std::string& text) -> std::string {
            const auto v = parse_number<std::uint64_t>(text);
            if (v && *v > kMaxSeed)
              return text + ": is out of range: a seed is 0 to 2^53-1 = " + std::to_string(kMaxSeed) +
                     " (the integers that every JSON reader keeps exactly)";
            return {};
          },
          ""))
      ->capture_default_str()
      ->group(group);
  app_.add_flag("-q,--quiet", common_.quiet, "print no information messages")->group(group);
  app_.add_flag("-v,--verbose", common_.verbose, "print more (repeat for even more)")->group(group);
  app_.add_option("--progress", common_.progress, "progress bar on stderr: auto (when a terminal), always, never")
      ->check(CLI::IsMember({"auto", "always", "never"}))
      ->capture_default_str()
      ->group(group);
  app_.add_flag("--no-history", common_.no_history, "add no provenance entry to the output (byte-identical reruns)")
      ->group(group);
  app_.add_flag("-f,--force", common_.force, "write binary output to a terminal")->group(group);
}

void Tool::add_input_option(std::string& input) {
  app_.add_option("input", input, "descriptor set to read ('-' = stdin; the encoding is detected)")
      ->capture_default_str();
}

void Tool::add_output_options(const std::string& what) {
  app_.add_option("-o,--output", common_.output, what)->capture_default_str();
  app_.add_option("-O,--output-format", common_.output_format,
                  "encoding of the output: auto (.h5 -> h5, .jsonl -> text, else stream), stream, h5, text")
      ->check(CLI::IsMember({"auto", "stream", "h5", "hdf5", "text"}))
      ->capture_default_str();
}

void Tool::add_max_pixels_option(std::uint64_t& max_pixels) {
  app_.add_option_function<std::string>(
          "--max-pixels",
          [&max_pixels](const std::string& text) {
            const auto value = parse_number<std::uint64_t>(text);
            if (!value)
              throw CLI::ValidationError("--max-pixels", "'" + text + "' " + number_problem<std::uint64_t>(text));
            max_pixels = *value;
          },
          "refuse an image of more than N pixels (width x height), checked from its header before decoding; 0 = no "
          "cap (and formats without a header check are tried too)")
      ->type_name("UINT")
      ->default_str(std::to_string(max_pixels));
}

int Tool::run(int argc, char** argv, const std::function<void()>& body) {
  add_common_options();
  tune_allocator();
  argv_.assign(argv, argv + argc);
  if (!argv_.empty()) argv_[0] = name_;
  install_signal_handlers();
  check_numeric_options(app_);
  try {
    app_.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app_.exit(e) == 0 ? kSuccess : kFailure;
  } catch (const CLI::CallForAllHelp& e) {
    return app_.exit(e) == 0 ? kSuccess : kFailure;
  } catch (const CLI::CallForVersion& e) {
    return app_.exit(e) == 0 ? kSuccess : kFailure;
  } catch (const CLI::ParseError& e) {
    const auto* conversion = dynamic_cast<const CLI::ConversionError*>(&e);
    const auto range = conversion ? numeric_range_error(app_, *conversion) : std::nullopt;
    std::cerr << name_ << ": error: " << (range ? *range : std::string(e.what())) << "\n"
              << "Run '" << name_ << " --help' for more information.\n";
    return kUsage;
  }
  cap_threads();
  auto fail = [&](const char* msg, int code) {
    std::cout.flush();
    std::cerr << name_ << ": error: " << msg << "\n";
    return code;
  };
  try {
    body();
    std::cout.flush();
    if (!std::cout) throw IoError("stdout: write failed");
    return kSuccess;
  } catch (const UsageError& e) {
    return fail(e.what(), kUsage);
  } catch (const Error& e) {
    return fail(e.what(), kFailure);
  } catch (const std::bad_alloc&) {
    return fail("out of memory", kFailure);
  } catch (const std::exception& e) {
    return fail(e.what(), kFailure);
  }
}

void Tool::info(const std::string& msg) const {
  if (!common_.quiet) std::cerr << name_ << ": " << msg << "\n";
}

void Tool::verbose(const std::string& msg) const {
  if (common_.verbose > 0 && !common_.quiet) std::cerr << name_ << ": " << msg << "\n";
}

void Tool::warn(const std::string& msg) const { std::cerr << name_ << ": warning: " << msg << "\n"; }

ProvenanceEntry Tool::provenance(nlohmann::json details) const {
  ProvenanceEntry e;
  e.program = name_;
  e.version = kVersion;
  e.argv = argv_;
  e.time = utc_now();
  e.details = std::move(details);
  return e;
}

void Tool::add_history(Header& header, nlohmann::json details) const {
  if (!common_.no_history) header.history.push_back(provenance(std::move(details)));
}

io::Encoding Tool::output_encoding() const {
  if (common_.output_format == "auto")
    return io::is_std_stream(common_.output) ? io::Encoding::stream : io::encoding_for_path(common_.output);
  return io::parse_encoding(common_.output_format);
}

void Tool::refuse_binary_terminal(const std::string& path) const {
  if (io::is_std_stream(path) && !common_.force && ::isatty(STDOUT_FILENO))
    throw UsageError("refusing to write binary data to a terminal; redirect stdout, give -o FILE, or use -f");
}

std::unique_ptr<io::DescriptorWriter> Tool::open_output(const Header& header) const {
  const io::Encoding encoding = output_encoding();
  if (io::is_binary(encoding)) refuse_binary_terminal(common_.output);
  return io::open_writer(common_.output, encoding, header);
}

unsigned Tool::cores() { return std::max(1U, std::thread::hardware_concurrency()); }

void Tool::cap_threads() {
  const unsigned cap = kThreadsPerCore * cores();
  if (common_.threads <= cap) return;
  warn("-t " + std::to_string(common_.threads) + " is more than " + std::to_string(kThreadsPerCore) +
       " threads per core (" + std::to_string(cores()) + " cores); using " + std::to_string(cap));
  common_.threads = cap;
}

unsigned Tool::threads() const {
  if (common_.threads > 0) return common_.threads;
  return cores();
}

ProgressBar Tool::progress(std::string label, std::string unit) const {
  const bool enabled =
      common_.progress == "always" || (common_.progress == "auto" && !common_.quiet && ::isatty(STDERR_FILENO));
  return ProgressBar(enabled, std::move(label), std::move(unit));
}

std::string Tool::version_text(const std::string& name) {
  std::string text = name + " (vpr-cues) " + kVersion + "\n";
  std::string compiled;
  for (const auto* k : hamming::compiled()) compiled += (compiled.empty() ? "" : " ") + std::string(k->name);
  try {
    text += "hamming kernel: " + std::string(hamming::active().name);
  } catch (const Error& e) {
    text += "hamming kernel: none selected (" + std::string(e.what()) + ")";
  }
  text += " (compiled: " + compiled + "; cpu: " + hamming::cpu_features() + ")";
  return text;
}

}  // namespace vpr::cli
