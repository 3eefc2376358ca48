// The shared CLI skeleton (docs/design.md sec. 6): common options, exit codes, messages, progress,
// provenance, and descriptor-set outputs. Only this layer talks to the terminal and chooses exit codes.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/core/progress.hpp>
#include <vpr/io/descriptor_io.hpp>

namespace vpr::cli {

// Exit status of every tool: never anything else (CLI11's own codes are remapped, never 255).
enum ExitCode : int { kSuccess = 0, kFailure = 1, kUsage = 2 };

struct CommonOptions {
  std::string output = "-";
  std::string output_format = "auto";  // auto|stream|h5|text
  unsigned threads = 0;                // 0 = all cores
  std::uint64_t seed = 0;
  bool quiet = false;
  int verbose = 0;
  std::string progress = "auto";  // auto|always|never
  bool no_history = false;
  bool force = false;
};

// A progress bar on stderr ("label  120/454 images  38.2 images/s  ETA 0:09"), redrawn at most
// ten times a second; silent unless enabled.
class ProgressBar {
 public:
  ProgressBar(bool enabled, std::string label, std::string unit);
  ~ProgressBar();
  void update(std::uint64_t done, std::optional<std::uint64_t> total);
  void finish();  // final line, then a newline
  ProgressFn callback();

 private:
  void draw(std::uint64_t done, std::optional<std::uint64_t> total, bool final);
  bool enabled_;
  bool drawn_ = false;
  std::string label_, unit_;
  std::chrono::steady_clock::time_point start_, last_;
  std::uint64_t done_ = 0;
  std::optional<std::uint64_t> total_;
};

class Tool {
 public:
  // name: "vpr-inspect"; description: one line for --help.
  Tool(std::string name, std::string description);

  CLI::App& app() { return app_; }
  CommonOptions& common() { return common_; }
  const CommonOptions& common() const { return common_; }
  const std::string& name() const { return name_; }

  // Adds the positional descriptor-set input (default "-", stdin; the encoding is detected).
  void add_input_option(std::string& input);

  // Adds -o/--output and -O/--output-format (tools that write a descriptor set or another file).
  void add_output_options(const std::string& what = "output file ('-' = stdout)");

  // Adds --max-pixels N (the tools that decode images: vpr::image::Limits::max_pixels, whose
  // current value is the default shown). N is read with vpr::parse_number (exit 2 otherwise).
  void add_max_pixels_option(std::uint64_t& max_pixels);

  // Parses argv and runs body; returns the exit code. Prints errors as "<name>: error: <what>".
  // Every numeric option (unsigned, signed, real) is read with vpr::parse_number, whatever tool
  // added it: `--every -1` is "--every: -1: must not be negative" (exit 2), not 2^64-1.
  int run(int argc, char** argv, const std::function<void()>& body);

  // Messages on stderr: info unless --quiet, verbose only with -v, warnings always.
  void info(const std::string& msg) const;
  void verbose(const std::string& msg) const;
  void warn(const std::string& msg) const;

  // This run as a provenance entry (program, version, argv, UTC time).
  ProvenanceEntry provenance(nlohmann::json details = nlohmann::json::object()) const;
  // Appends provenance() to header.history unless --no-history.
  void add_history(Header& header, nlohmann::json details = nlohmann::json::object()) const;

  // The encoding for common().output given -O (auto: by file name, stdout -> stream).
  io::Encoding output_encoding() const;
  // Opens common().output for a descriptor set; refuses binary output to a terminal without -f.
  std::unique_ptr<io::DescriptorWriter> open_output(const Header& header) const;
  // Throws UsageError if `path` is stdout, stdout is a terminal, and -f was not given.
  void refuse_binary_terminal(const std::string& path) const;

  // Number of worker threads (-t; 0 = all cores). -t beyond kThreadsPerCore x cores() is capped
  // there after parsing, with one warning (more threads than that only cost memory and start-up,
  // and far more than the system allows would fail to start).
  unsigned threads() const;
  static constexpr unsigned kThreadsPerCore = 4;
  static unsigned cores();  // the machine's hardware threads (at least 1)
  // A progress bar that honours --progress and --quiet.
  ProgressBar progress(std::string label, std::string unit) const;

  // The --version text: program version and the Hamming kernel this machine uses.
  static std::string version_text(const std::string& name);

 private:
  void add_common_options();
  void cap_threads();
  std::string name_;
  CLI::App app_;
  CommonOptions common_;
  std::vector<std::string> argv_;
};

}  // namespace vpr::cli
