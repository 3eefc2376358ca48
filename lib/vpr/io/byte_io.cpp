#include <vpr/io/byte_io.hpp>

#include <fcntl.h>
#include <pthread.h>
#include <sched.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>
#include <set>

#include <vpr/core/error.hpp>

namespace vpr::io {

namespace {

constexpr std::size_t kBufferSize = 1 << 20;
// A source's read buffer starts small and doubles up to kBufferSize while reads fill it, so that a
// tool holding many small inputs open (vpr-merge over 1000 shard rankings) holds 4 KiB per input.
constexpr std::size_t kInitialBufferSize = 4 << 10;

std::string errno_text(int err) { return std::strerror(err); }

}  // namespace

// The registry of temporaries: a doubly linked list of nodes, one per live temporary file or
// uncommitted folder, allocated by the code that makes the file (never by the code that removes them).
// Its lock is one atomic word holding the owner's thread id, so that a crash handler can take it
// (async-signal-safe: a compare-exchange and nanosleep) and can tell that its own thread holds it.
// Normal code holds it for a handful of system calls (creating a temporary, a rename loop).
struct RegistryNode {
  RegistryNode* prev = nullptr;
  RegistryNode* next = nullptr;
  bool folder = false;
  std::string path;
};

namespace {

struct Registry {
  RegistryNode head;  // sentinel: head.next is the oldest node, head.prev the newest
  std::atomic<pid_t> owner{0};
  Registry() { head.prev = head.next = &head; }
};
static_assert(std::atomic<pid_t>::is_always_lock_free);

// Never destroyed: the signal thread may use it while the main thread runs static destructors.
Registry& registry() {
  static Registry* r = new Registry;
  return *r;
}

// Takes the registry's lock, waiting at most `max_wait_ns` (negative: as long as it takes); false if
// that passed. Yields first, then sleeps 0.1 ms at a time (the lock is held briefly; a waiter during
// a rename loop of thousands of files costs nothing).
bool acquire_registry(long long max_wait_ns) noexcept {
  auto& r = registry();
  const pid_t me = ::gettid();
  long long waited = 0;
  for (int attempt = 0;; ++attempt) {
    pid_t expected = 0;
    if (r.owner.compare_exchange_weak(expected, me, std::memory_order_acquire)) return true;
    if (max_wait_ns >= 0 && waited >= max_wait_ns) return false;
    if (attempt < 64) {
      ::sched_yield();
    } else {
      const timespec pause{0, 100000};
      ::nanosleep(&pause, nullptr);
      waited += 100000;
    }
  }
}
void release_registry() noexcept { registry().owner.store(0, std::memory_order_release); }

// Holds the registry's lock for a scope, with the termination and crash signals blocked in this
// thread: one sent (kill) meanwhile waits for the end of the scope, so that it never interrupts a
// change of the registry or a rename loop half-way; another thread that takes it waits for the lock.
// (A fault of this very thread in the scope ends the process at once: the kernel does not wait.)
struct RegistryHold {
  RegistryHold() {
    sigset_t set;
    sigemptyset(&set);
    for (int sig : {SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT}) sigaddset(&set, sig);
    pthread_sigmask(SIG_BLOCK, &set, &saved_);
    acquire_registry(-1);
  }
  ~RegistryHold() {
    release_registry();
    pthread_sigmask(SIG_SETMASK, &saved_, nullptr);
  }
  sigset_t saved_;
  RegistryHold(const RegistryHold&) = delete;
  RegistryHold& operator=(const RegistryHold&) = delete;
};

// Linking and unlinking a node: with the lock held.
void link_node(RegistryNode* n) noexcept {
  auto& h = registry().head;
  n->prev = h.prev;
  n->next = &h;
  h.prev->next = n;
  h.prev = n;
}
void unlink_node(RegistryNode* n) noexcept {
  n->prev->next = n->next;
  n->next->prev = n->prev;
  n->prev = n->next = nullptr;
}
// Unlinks `n` (if any) under the lock and frees it.
void unregister_node(RegistryNode*& n) noexcept {
  if (n == nullptr) return;
  {
    RegistryHold hold;
    unlink_node(n);
  }
  delete n;
  n = nullptr;
}

// The removal itself, with the lock held: files first, then folders newest (innermost) first.
void remove_registered_locked() noexcept {
  auto& h = registry().head;
  for (RegistryNode* n = h.next; n != &h; n = n->next)
    if (!n->folder) ::unlink(n->path.c_str());
  for (RegistryNode* n = h.prev; n != &h; n = n->prev)
    if (n->folder) ::rmdir(n->path.c_str());
}

thread_local std::mt19937_64 temp_rng{std::random_device{}()};

}  // namespace

std::string display_name(const std::string& path, bool output) {
  if (is_std_stream(path)) return output ? "stdout" : "stdin";
  return path;
}

bool writes_in_place(const std::string& path) {
  if (is_std_stream(path)) return true;
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);  // follows symbolic links
  return !ec && std::filesystem::exists(status) && !std::filesystem::is_regular_file(status) &&
         !std::filesystem::is_directory(status);
}

void remove_registered_temporaries(bool hold) noexcept {
  acquire_registry(-1);
  remove_registered_locked();
  if (!hold) release_registry();
}

void remove_registered_temporaries_after_crash() noexcept {
  if (registry().owner.load(std::memory_order_relaxed) == ::gettid()) return;  // the crash is inside a change
  if (!acquire_registry(10000000000LL)) return;
  remove_registered_locked();
}

void write_fd(int fd, const void* data, std::size_t n, const std::string& name) {
  const auto* p = static_cast<const std::uint8_t*>(data);
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      throw IoError(name + ": write failed: " + errno_text(errno));
    }
    p += w;
    n -= static_cast<std::size_t>(w);
  }
}

// ---------------------------------------------------------------------------------------------
// ByteSource

ByteSource::ByteSource(const std::string& path) : path_(path), name_(display_name(path, false)) {
  if (is_std_stream(path)) {
    fd_ = STDIN_FILENO;
  } else {
    fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd_ < 0) throw IoError(path + ": cannot open: " + errno_text(errno));
    owns_fd_ = true;
    if (std::filesystem::is_directory(path)) {
      ::close(fd_);
      throw IoError(path + ": is a directory");
    }
  }
  buf_.resize(kInitialBufferSize);
}

ByteSource::ByteSource(InMemory, std::string_view bytes, const std::string& name)
    : path_(name), name_(name), eof_(true) {
  buf_.assign(bytes.begin(), bytes.end());
  end_ = buf_.size();
}

ByteSource::~ByteSource() {
  if (owns_fd_) ::close(fd_);
}

bool ByteSource::fill(std::size_t want) {
  while (end_ - begin_ < want && !eof_) {
    if (begin_ > 0) {  // compact
      std::memmove(buf_.data(), buf_.data() + begin_, end_ - begin_);
      end_ -= begin_;
      begin_ = 0;
    }
    if (buf_.size() < want) buf_.resize(want);
    const std::size_t room = buf_.size() - end_;
    const ssize_t r = ::read(fd_, buf_.data() + end_, room);
    if (r < 0) {
      if (errno == EINTR) continue;
      throw IoError(name_ + ": read failed: " + errno_text(errno));
    }
    if (r == 0)
      eof_ = true;
    else
      end_ += static_cast<std::size_t>(r);
    if (static_cast<std::size_t>(r) == room && buf_.size() < kBufferSize)
      buf_.resize(std::min(kBufferSize, 2 * buf_.size()));
  }
  return end_ - begin_ >= want;
}

std::span<const std::uint8_t> ByteSource::peek(std::size_t n) {
  fill(n);
  return {buf_.data() + begin_, std::min(n, end_ - begin_)};
}

std::size_t ByteSource::read(void* out, std::size_t n) {
  auto* dst = static_cast<std::uint8_t*>(out);
  std::size_t done = 0;
  while (done < n) {
    if (begin_ == end_) {
      // Large reads bypass the buffer.
      if (n - done >= buf_.size() && !eof_) {
        const ssize_t r = ::read(fd_, dst + done, n - done);
        if (r < 0) {
          if (errno == EINTR) continue;
          throw IoError(name_ + ": read failed: " + errno_text(errno));
        }
        if (r == 0) {
          eof_ = true;
          break;
        }
        done += static_cast<std::size_t>(r);
        continue;
      }
      if (!fill(1)) break;
    }
    const std::size_t take = std::min(n - done, end_ - begin_);
    std::memcpy(dst + done, buf_.data() + begin_, take);
    begin_ += take;
    done += take;
  }
  consumed_ += done;
  return done;
}

void ByteSource::read_exact(void* out, std::size_t n, const std::string& what) {
  const std::size_t got = read(out, n);
  if (got != n)
    throw TruncatedError(name_ + ": truncated: input ends inside " + what + " (" + std::to_string(got) + " of " +
                         std::to_string(n) + " bytes at offset " + std::to_string(consumed_ - got) + ")");
}

bool ByteSource::read_until(std::string& out, char delim, std::size_t max) {
  std::size_t room = max;
  for (;;) {
    if (room == 0) return false;
    if (begin_ == end_ && !fill(1)) return false;
    const auto* start = buf_.data() + begin_;
    const std::size_t avail = std::min(end_ - begin_, room);
    const auto* hit = static_cast<const std::uint8_t*>(std::memchr(start, delim, avail));
    const std::size_t take = hit ? static_cast<std::size_t>(hit - start) : avail;
    out.append(reinterpret_cast<const char*>(start), take);
    begin_ += take;
    consumed_ += take;
    room -= take;
    if (hit) {
      ++begin_;
      ++consumed_;
      return true;
    }
  }
}

std::vector<std::uint8_t> ByteSource::read_all() {
  std::vector<std::uint8_t> out;
  std::uint8_t chunk[1 << 16];
  for (;;) {
    const std::size_t got = read(chunk, sizeof chunk);
    out.insert(out.end(), chunk, chunk + got);
    if (got < sizeof chunk) break;
  }
  return out;
}

LineReader::LineReader(ByteSource& src, std::size_t max_line, bool complete)
    : src_(src), max_line_(max_line), complete_(complete) {}

bool LineReader::next(std::string& line) {
  line.clear();
  // One byte past the limit tells a line of exactly max_line_ bytes from a longer one.
  const bool ended = src_.read_until(line, '\n', max_line_ + 1);
  if (!ended && line.empty()) return false;  // end of input
  ++line_;
  if (line.size() > max_line_)
    fail("the line is longer than " + std::to_string(max_line_) + " bytes, the limit of this format");
  if (!ended && complete_)
    throw TruncatedError(src_.name() + ": truncated: the last line (line " + std::to_string(line_) + ", " +
                         std::to_string(line.size()) + " bytes) has no line end; the writer was cut off");
  if (!line.empty() && line.back() == '\r') line.pop_back();
  return true;
}

std::string LineReader::where() const { return src_.name() + ": line " + std::to_string(line_); }

void LineReader::fail(const std::string& what) const { throw FormatError(where() + ": " + what); }

// ---------------------------------------------------------------------------------------------
// AtomicFile

namespace {

// The folder of a path ("." for a bare name).
std::string folder_of(const std::string& path) {
  const std::filesystem::path p(path);
  return p.has_parent_path() ? p.parent_path().string() : std::string(".");
}

// The file an output to `path` writes: `path`, or the end of its chain of symbolic links, a relative
// target read from its link's folder (as the kernel does). The end need not exist yet; its folder
// must. At most 40 links, the kernel's own limit (ELOOP).
std::string output_target(const std::string& path) {
  namespace fs = std::filesystem;
  fs::path p(path);
  std::error_code ec;
  int links = 0;
  for (; fs::is_symlink(p, ec); ++links) {
    if (links == 40) throw IoError(path + ": too many levels of symbolic links");
    const fs::path to = fs::read_symlink(p, ec);
    if (ec) throw IoError(path + ": cannot read the symbolic link: " + ec.message());
    p = to.is_absolute() ? to : p.parent_path() / to;
  }
  if (links > 0 && !fs::is_directory(folder_of(p.string()), ec))
    throw IoError(path + ": is a symbolic link to " + p.string() + ", whose folder does not exist");
  return p.string();
}

// fsync(2) of a folder, so that the renames in it survive a power loss. Best effort: a file system
// that cannot sync folders (EINVAL) has nothing more to offer.
void sync_folder(const std::string& dir) noexcept {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

}  // namespace

AtomicFile::AtomicFile(const std::string& path) : path_(path) {
  namespace fs = std::filesystem;
  std::error_code ec;  // a loop of links (ELOOP) is output_target's error
  if (fs::is_directory(path, ec)) throw IoError(path + ": is a directory");
  if (writes_in_place(path)) throw IoError(path + ": not a regular file; it is written in place, not replaced");
  path_ = output_target(path);  // a link's target is written, the link stays
  const fs::path target(path_);
  const fs::path dir = folder_of(path_);
  auto node = std::make_unique<RegistryNode>();
  // Created and registered in one hold of the registry: a signal's cleanup sees every temporary
  // that exists.
  RegistryHold hold;
  int err = 0;
  for (int attempt = 0; attempt < 100 && fd_ < 0; ++attempt) {
    char suffix[32];
    std::snprintf(suffix, sizeof suffix, ".%d.%08llx.tmp", static_cast<int>(::getpid()),
                  static_cast<unsigned long long>(temp_rng() & 0xFFFFFFFFULL));
    std::string leaf(1, '.');  // appended piecewise: g++ 12 misreports "." + string (-Wrestrict)
    leaf += target.filename().string();
    leaf += suffix;
    temp_ = (dir / leaf).string();
    fd_ = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    err = errno;
    if (fd_ < 0 && err != EEXIST) break;
  }
  if (fd_ < 0 && err != EEXIST) throw IoError(path + ": cannot create: " + errno_text(err));
  if (fd_ < 0) throw IoError(path + ": cannot create a temporary file beside it");
  node->path = temp_;
  node_ = node.release();
  link_node(node_);
}

AtomicFile::~AtomicFile() {
  if (fd_ >= 0) ::close(fd_);
  if (node_ == nullptr) return;  // committed
  {
    RegistryHold hold;
    ::unlink(temp_.c_str());
    unlink_node(node_);
  }
  delete node_;
}

void AtomicFile::close_fd() {
  if (fd_ >= 0 && ::close(fd_) != 0) {
    fd_ = -1;
    throw IoError(path_ + ": write failed: " + errno_text(errno));
  }
  fd_ = -1;
}

void AtomicFile::sync_and_close() {
  if (fd_ >= 0 && ::fsync(fd_) != 0 && errno != EINVAL && errno != EROFS)
    throw IoError(path_ + ": write failed: " + errno_text(errno));
  close_fd();
}

void AtomicFile::commit() { commit_together({this}); }

void AtomicFile::commit_together(const std::vector<AtomicFile*>& files) {
  std::vector<AtomicFile*> todo;
  for (AtomicFile* f : files)
    if (!f->committed_) {
      f->sync_and_close();  // the data is on disk before any name changes
      todo.push_back(f);
    }
  if (todo.empty()) return;
  struct Renamed {
    AtomicFile* file;
    bool swapped;    // the name's previous file is under the temporary name
    bool overwrote;  // the name's previous file is gone (a file system without RENAME_EXCHANGE)
  };
  std::vector<Renamed> renamed;
  renamed.reserve(todo.size());
  std::set<std::string> folders;
  for (const AtomicFile* f : todo) folders.insert(folder_of(f->path_));
  std::string failure;
  {
    RegistryHold hold;  // a signal's cleanup waits for the whole loop
    for (AtomicFile* f : todo) {
      // The file was created 0666 & ~umask by open(); a rename keeps that mode.
      const char* from = f->temp_.c_str();
      const char* to = f->path_.c_str();
      if (::renameat2(AT_FDCWD, from, AT_FDCWD, to, RENAME_EXCHANGE) == 0) {
        renamed.push_back({f, true, false});
        continue;
      }
      int err = errno;
      if (err == ENOENT || err == EINVAL || err == ENOSYS || err == ENOTSUP) {
        // Nothing under the name (ENOENT), or a file system that cannot swap two names.
        struct stat st {};
        const bool existed = err != ENOENT && ::lstat(to, &st) == 0;
        if (::rename(from, to) == 0) {
          renamed.push_back({f, false, existed});
          continue;
        }
        err = errno;
      }
      // Put back what this commit renamed, newest first.
      std::size_t kept = 0, unrestorable = 0;
      for (auto it = renamed.rbegin(); it != renamed.rend(); ++it) {
        const char* t = it->file->temp_.c_str();
        const char* p = it->file->path_.c_str();
        if (it->overwrote) {
          ++kept;
        } else if (it->swapped ? ::renameat2(AT_FDCWD, t, AT_FDCWD, p, RENAME_EXCHANGE) != 0 : ::rename(p, t) != 0) {
          ++unrestorable;
        }
      }
      failure = f->path_ + ": cannot rename the temporary file into place: " + errno_text(err);
      if (!renamed.empty()) {
        failure += "; the " + std::to_string(renamed.size()) + " file(s) of this commit renamed before it are put back";
        if (kept > 0)
          failure += ", except " + std::to_string(kept) +
                     " that replaced a file on a file system that cannot swap names (the new file stays there)";
        if (unrestorable > 0) failure += ", except " + std::to_string(unrestorable) + " that could not be moved back";
      }
      break;
    }
    if (failure.empty())
      for (const Renamed& r : renamed) {
        if (r.swapped) ::unlink(r.file->temp_.c_str());  // the previous file
        r.file->committed_ = true;
        unlink_node(r.file->node_);
      }
  }
  if (!failure.empty()) throw IoError(failure);
  for (const Renamed& r : renamed) {
    delete r.file->node_;
    r.file->node_ = nullptr;
  }
  for (const std::string& dir : folders) sync_folder(dir);
}

// ---------------------------------------------------------------------------------------------
// ByteSink

ByteSink::ByteSink(const std::string& path) : path_(path), name_(display_name(path, true)) {
  if (is_std_stream(path)) {
    fd_ = STDOUT_FILENO;
  } else if (writes_in_place(path)) {
    fd_ = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd_ < 0) throw IoError(path + ": cannot open for writing: " + errno_text(errno));
    owns_fd_ = true;
  } else {
    file_ = std::make_unique<AtomicFile>(path);
    fd_ = file_->fd();
  }
  buf_.reserve(kBufferSize);
}

ByteSink::~ByteSink() {
  if (owns_fd_) ::close(fd_);
}

void ByteSink::flush() {
  if (!buf_.empty()) write_fd(fd_, buf_.data(), buf_.size(), name_);
  buf_.clear();
}

void ByteSink::write(const void* data, std::size_t n) {
  if (buf_.size() + n > kBufferSize) {
    flush();
    if (n >= kBufferSize) {
      write_fd(fd_, data, n, name_);
      return;
    }
  }
  const auto* p = static_cast<const std::uint8_t*>(data);
  buf_.insert(buf_.end(), p, p + n);
}

void ByteSink::commit() {
  flush();
  if (file_) file_->commit();
  if (owns_fd_) {
    owns_fd_ = false;
    if (::close(fd_) != 0) throw IoError(name_ + ": write failed: " + errno_text(errno));
  }
}

void ByteSink::finish() {
  flush();
  std::vector<std::uint8_t>().swap(buf_);  // a run with thousands of outputs keeps no buffer per output
  if (file_) file_->sync_and_close();
}

void ByteSink::commit_together(const std::vector<std::unique_ptr<ByteSink>>& sinks) {
  std::vector<AtomicFile*> files;
  for (const auto& sink : sinks) {
    sink->flush();
    if (sink->file_) files.push_back(sink->file_.get());
  }
  AtomicFile::commit_together(files);
  for (const auto& sink : sinks) sink->commit();  // closes devices and FIFOs; the files are committed
}

// ---------------------------------------------------------------------------------------------
// OutputSet

OutputSet::~OutputSet() {
  if (committed_) return;
  files_.clear();  // removes the temporary files
  std::error_code ec;
  for (auto it = created_.rbegin(); it != created_.rend(); ++it) std::filesystem::remove(*it, ec);  // only if empty
  for (RegistryNode*& node : folders_) unregister_node(node);
}

void OutputSet::write(const std::string& path, const void* data, std::size_t n) {
  if (writes_in_place(path)) {
    const auto* p = static_cast<const std::uint8_t*>(data);
    held_.push_back({path, std::vector<std::uint8_t>(p, p + n)});
    return;
  }
  auto file = std::make_unique<AtomicFile>(path);
  write_fd(file->fd(), data, n, path);
  file->sync_and_close();  // a run may write thousands: keep no descriptor open per file
  files_.push_back(std::move(file));
}

void OutputSet::create_folder(const std::string& dir) {
  namespace fs = std::filesystem;
  std::vector<fs::path> missing;  // innermost first
  std::error_code ec;
  for (fs::path p = fs::path(dir).lexically_normal(); !p.empty() && !fs::exists(p, ec); p = p.parent_path()) {
    missing.push_back(p);
    if (p == p.parent_path()) break;
  }
  // Registered before they are made, so that a signal's cleanup removes them (rmdir(2) of a folder
  // that is not there yet or not empty does nothing).
  folders_.reserve(folders_.size() + missing.size());
  for (auto it = missing.rbegin(); it != missing.rend(); ++it) {
    auto node = std::make_unique<RegistryNode>();
    node->folder = true;
    node->path = it->string();
    {
      RegistryHold hold;
      link_node(node.get());
    }
    folders_.push_back(node.release());
  }
  fs::create_directories(dir, ec);
  for (auto it = missing.rbegin(); it != missing.rend(); ++it) created_.push_back(it->string());  // removed if empty
  if (ec || !fs::is_directory(dir)) throw IoError(dir + ": cannot create the folder: " + ec.message());
}

void OutputSet::commit() {
  for (const auto& h : held_) {
    ByteSink sink(h.path);
    sink.write(h.bytes.data(), h.bytes.size());
    sink.commit();
  }
  std::vector<AtomicFile*> files;
  for (const auto& f : files_) files.push_back(f.get());
  AtomicFile::commit_together(files);
  committed_ = true;
  for (RegistryNode*& node : folders_) unregister_node(node);  // the folders stay
}

std::uint32_t crc32_update(std::uint32_t crc, const void* data, std::size_t n) {
  const auto* p = static_cast<const Bytef*>(data);
  while (n > 0) {  // zlib takes uInt lengths
    const auto take = static_cast<uInt>(std::min<std::size_t>(n, std::numeric_limits<uInt>::max()));
    crc = static_cast<std::uint32_t>(::crc32(crc, p, take));
    p += take;
    n -= take;
  }
  return crc;
}

}  // namespace vpr::io
