// bench_startup: CPU seconds per start of the tools (user + sys of the children, from getrusage),
// for the runs a sweep repeats thousands of times: `vpr-augment --cue kc:9x9` on a small set and
// `vpr-evaluate` without PNG output, against `vpr-query` as the peer (a tool that never decoded an
// image), and `vpr-extract` of one image for contrast (it decodes, so it loads the image codecs).
// Target: augment and evaluate under 0.03 s each.
//
//   bench_startup [RUNS]      (default 40 runs of each; tools from VPR_BIN_DIR)
#include <sys/resource.h>
#include <sys/time.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

// Runs argv (stdout and stderr to /dev/null) and returns its exit status; the child's CPU time is
// accumulated in RUSAGE_CHILDREN.
int run(const std::vector<std::string>& argv) {
  const pid_t pid = fork();
  if (pid < 0) {
    std::perror("fork");
    std::exit(1);
  }
  if (pid == 0) {
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    if (!std::freopen("/dev/null", "w", stdout) || !std::freopen("/dev/null", "w", stderr)) _exit(126);
    execv(args[0], args.data());
    _exit(127);
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

double children_cpu() {
  rusage u{};
  getrusage(RUSAGE_CHILDREN, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
}

void must(const std::vector<std::string>& argv) {
  if (run(argv) != 0) {
    std::fprintf(stderr, "bench_startup: set-up step failed: %s\n", argv[0].c_str());
    std::exit(1);
  }
}

// CPU seconds per run of argv over `runs` runs (after one warm-up run).
double per_start(const std::vector<std::string>& argv, int runs) {
  if (run(argv) != 0) {
    std::fprintf(stderr, "bench_startup: %s failed\n", argv[0].c_str());
    std::exit(1);
  }
  const double before = children_cpu();
  for (int i = 0; i < runs; ++i) run(argv);
  return (children_cpu() - before) / runs;
}

}  // namespace

int main(int argc, char** argv) {
  const int runs = argc > 1 ? std::atoi(argv[1]) : 40;
  if (runs <= 0) {
    std::fprintf(stderr, "usage: bench_startup [RUNS]\n");
    return 2;
  }
  const std::string bin = VPR_BIN_DIR;
  const std::string corridor = std::string(VPR_SOURCE_DIR) + "/tests/data/corridor/query/";
  const fs::path work = fs::temp_directory_path() / ("bench_startup." + std::to_string(getpid()));
  fs::create_directories(work);
  const std::string w = work.string() + "/";

  // A small set: ORB of three corridor images, its brute-force index, a ranking and ground truth.
  must({bin + "/vpr-extract", "-q", "--no-history", corridor + "0000000.jpg", corridor + "0000001.jpg",
        corridor + "0000002.jpg", "-o", w + "db.vprs"});
  must({bin + "/vpr-index", "-q", "--method", "bf", w + "db.vprs", "-o", w + "db.idx"});
  must({bin + "/vpr-query", "-q", "--index", w + "db.idx", w + "db.vprs", "-o", w + "r.tsv"});
  {
    std::ofstream gt(w + "gt.tsv");
    for (int i = 0; i < 3; ++i) gt << corridor << "000000" << i << ".jpg\t" << corridor << "000000" << i << ".jpg\n";
  }

  struct Tool {
    const char* label;
    std::vector<std::string> argv;
  };
  const std::vector<Tool> tools = {
      {"vpr-query (peer)", {bin + "/vpr-query", "-q", "--index", w + "db.idx", w + "db.vprs", "-o", "/dev/null"}},
      {"vpr-augment --cue kc:9x9", {bin + "/vpr-augment", "-q", "--cue", "kc:9x9", w + "db.vprs", "-o", "/dev/null"}},
      {"vpr-evaluate (no PNG)", {bin + "/vpr-evaluate", "-q", "-g", w + "gt.tsv", w + "r.tsv", "-o", "/dev/null"}},
      {"vpr-extract (1 image)",
       {bin + "/vpr-extract", "-q", "--no-history", corridor + "0000000.jpg", "-o", "/dev/null"}},
  };
  std::vector<double> cpu;
  for (const auto& t : tools) cpu.push_back(per_start(t.argv, runs));

  std::printf("CPU seconds per start (user+sys of the children, %d runs each)\n\n", runs);
  std::printf("| run | CPU s per start | ratio to vpr-query |\n|---|---:|---:|\n");
  for (std::size_t i = 0; i < tools.size(); ++i)
    std::printf("| %s | %.4f | %.2f |\n", tools[i].label, cpu[i], cpu[i] / cpu[0]);
  const bool met = cpu[1] < 0.03 && cpu[2] < 0.03;
  std::printf("\ntarget (augment and evaluate under 0.030 s): %s\n", met ? "met" : "NOT met");
  fs::remove_all(work);
  return 0;
}
