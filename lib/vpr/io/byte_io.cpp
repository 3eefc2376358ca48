#include <vpr/io/byte_io.hpp>

#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <mutex>
#include <random>

#include <vpr/core/error.hpp>

namespace vpr::io {

namespace {

constexpr std::size_t kBufferSize = 1 << 20;
// A source's read buffer starts small and doubles up to kBufferSize while reads fill it, so that a
// tool holding many small inputs open (vpr-merge over 1000 shard rankings) holds 4 KiB per input.
constexpr std::size_t kInitialBufferSize = 4 << 10;

std::string errno_text(int err) { return std::strerror(err); }

// Registry of live temporary paths for the signal handler. A fixed array of fixed-size buffers so
// that the handler only reads plain memory; slots are claimed and released under a mutex by normal
// code, and `used` flags are atomics read by the handler.
constexpr std::size_t kSlots = 64;
constexpr std::size_t kPathMax = 4096;
struct TempRegistry {
  std::array<std::array<char, kPathMax>, kSlots> paths{};
  std::array<std::atomic<bool>, kSlots> used{};
  std::mutex mutex;
};
TempRegistry& registry() {
  static TempRegistry r;
  return r;
}
int register_temp(const std::string& path) {
  if (path.size() >= kPathMax) return -1;
  auto& r = registry();
  std::lock_guard lock(r.mutex);
  for (std::size_t i = 0; i < kSlots; ++i) {
    if (!r.used[i].load()) {
      std::memcpy(r.paths[i].data(), path.c_str(), path.size() + 1);
      r.used[i].store(true);
      return static_cast<int>(i);
    }
  }
  return -1;
}
void unregister_temp(int slot) {
  if (slot < 0) return;
  auto& r = registry();
  std::lock_guard lock(r.mutex);
  r.used[static_cast<std::size_t>(slot)].store(false);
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

void unlink_registered_temporaries() noexcept {
  auto& r = registry();
  for (std::size_t i = 0; i < kSlots; ++i)
    if (r.used[i].load()) ::unlink(r.paths[i].data());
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

AtomicFile::AtomicFile(const std::string& path) : path_(path) {
  namespace fs = std::filesystem;
  if (fs::is_directory(path)) throw IoError(path + ": is a directory");
  if (writes_in_place(path)) throw IoError(path + ": not a regular file; it is written in place, not replaced");
  std::error_code ec;
  if (fs::is_symlink(path, ec)) {  // replace what the link points to, keep the link
    const fs::path resolved = fs::weakly_canonical(path, ec);
    if (ec) throw IoError(path + ": cannot resolve the symbolic link: " + ec.message());
    path_ = resolved.string();
  }
  const fs::path target(path_);
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  for (int attempt = 0; attempt < 100 && fd_ < 0; ++attempt) {
    char suffix[32];
    std::snprintf(suffix, sizeof suffix, ".%d.%08llx.tmp", static_cast<int>(::getpid()),
                  static_cast<unsigned long long>(temp_rng() & 0xFFFFFFFFULL));
    std::string leaf(1, '.');  // appended piecewise: g++ 12 misreports "." + string (-Wrestrict)
    leaf += target.filename().string();
    leaf += suffix;
    temp_ = (dir / leaf).string();
    fd_ = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd_ < 0 && errno != EEXIST) throw IoError(path + ": cannot create: " + errno_text(errno));
  }
  if (fd_ < 0) throw IoError(path + ": cannot create a temporary file beside it");
  slot_ = register_temp(temp_);
}

AtomicFile::~AtomicFile() {
  if (fd_ >= 0) ::close(fd_);
  if (!committed_) ::unlink(temp_.c_str());
  unregister_temp(slot_);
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

void AtomicFile::commit() {
  if (committed_) return;
  sync_and_close();
  // The file was created 0666 & ~umask by open(); rename keeps that mode.
  if (std::rename(temp_.c_str(), path_.c_str()) != 0)
    throw IoError(path_ + ": cannot rename the temporary file into place: " + errno_text(errno));
  committed_ = true;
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
  if (file_) file_->sync_and_close();
}

// ---------------------------------------------------------------------------------------------
// OutputSet

OutputSet::~OutputSet() {
  if (committed_) return;
  files_.clear();  // removes the temporary files
  std::error_code ec;
  for (auto it = created_.rbegin(); it != created_.rend(); ++it) std::filesystem::remove(*it, ec);  // only if empty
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
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) throw IoError(dir + ": cannot create the folder: " + ec.message());
  for (auto it = missing.rbegin(); it != missing.rend(); ++it) created_.push_back(it->string());
}

void OutputSet::commit() {
  for (const auto& h : held_) {
    ByteSink sink(h.path);
    sink.write(h.bytes.data(), h.bytes.size());
    sink.commit();
  }
  for (auto& f : files_) f->commit();
  committed_ = true;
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
