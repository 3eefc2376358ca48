// Byte sources and sinks, with '-' meaning stdin/stdout (handled here and nowhere else).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace vpr::io {

// True for the path "-", which means stdin (reading) or stdout (writing).
inline bool is_std_stream(const std::string& path) { return path == "-"; }
// Name of a path for messages: "stdin"/"stdout" for "-", else the path.
std::string display_name(const std::string& path, bool output);
// True if an output to `path` is written straight into it rather than through a temporary file and
// a rename: "-" (stdout) and existing files that are not regular files (/dev/null, a FIFO, a
// terminal). Renaming onto those would replace the device or pipe with a regular file.
bool writes_in_place(const std::string& path);

// A buffered byte source over a file descriptor.
class ByteSource {
 public:
  // Opens `path` ("-" = stdin). Throws IoError naming the file.
  explicit ByteSource(const std::string& path);
  // Bytes already in memory (parsers given a string, fuzz targets), named `name` in messages.
  struct InMemory {};
  ByteSource(InMemory, std::string_view bytes, const std::string& name);
  ~ByteSource();
  ByteSource(const ByteSource&) = delete;
  ByteSource& operator=(const ByteSource&) = delete;

  const std::string& name() const { return name_; }  // for messages
  const std::string& path() const { return path_; }  // as given ("-" for stdin)

  // Up to n bytes ahead without consuming them (fewer only at end of input).
  std::span<const std::uint8_t> peek(std::size_t n);
  // Reads up to n bytes; returns the count, which is less than n only at end of input.
  std::size_t read(void* out, std::size_t n);
  // Reads exactly n bytes or throws TruncatedError("<name>: truncated: <what> ...").
  void read_exact(void* out, std::size_t n, const std::string& what);
  // Appends to `out` the bytes up to the next `delim` (consumed, not appended), but at most `max`
  // bytes; returns true if the delimiter was found. A false return means end of input or, with
  // `max` bytes appended, that the limit was reached (the rest of the line is not read).
  bool read_until(std::string& out, char delim, std::size_t max);
  // Reads everything that is left.
  std::vector<std::uint8_t> read_all();
  // Total bytes consumed so far.
  std::uint64_t offset() const { return consumed_; }

 private:
  bool fill(std::size_t want);  // makes at least `want` bytes available if the input has them
  std::string path_, name_;
  int fd_ = -1;
  bool owns_fd_ = false;
  bool eof_ = false;
  std::vector<std::uint8_t> buf_;
  std::size_t begin_ = 0, end_ = 0;
  std::uint64_t consumed_ = 0;
};

// The longest line the line-based text formats accept by default, in bytes without the line end
// (rankings, ground truth in every form, image lists, cue tables, text vocabularies; the formats/
// pages say so).
inline constexpr std::size_t kMaxLineBytes = std::size_t{1} << 20;

// The one reader of line-based text: streams `src` line by line, each line at most `max_line` bytes,
// so that no input (a 100 MB line, /dev/zero) costs more than about `max_line` bytes of memory.
// A longer line is FormatError("<name>: line N: the line is longer than <max> bytes ..."). With
// `complete`, every line must end with '\n', the last one too (the formats a writer streams:
// rankings, ground-truth TSV): a last line without it was cut off, TruncatedError("<name>:
// truncated: the last line (line N, K bytes) has no line end; the writer was cut off").
class LineReader {
 public:
  LineReader(ByteSource& src, std::size_t max_line = kMaxLineBytes, bool complete = false);
  // The next line without its '\n' and one trailing '\r'; false at end of input.
  bool next(std::string& line);
  // The number of the line `next` returned last (1 = the first).
  std::size_t line_number() const { return line_; }
  const std::string& name() const { return src_.name(); }
  // "<name>: line N", for messages.
  std::string where() const;
  // Throws FormatError("<name>: line N: <what>").
  [[noreturn]] void fail(const std::string& what) const;

 private:
  ByteSource& src_;
  std::size_t max_line_;
  bool complete_;
  std::size_t line_ = 0;
};

// A file output that appears under its final name only when complete: data goes to a temporary file
// in the same folder, commit() renames it. Destroyed without commit() (an error, an exception), the
// temporary file is removed; a temporary name left by a killed process never has the final name.
// The temporary path is registered (any number of them) so that the CLI's signal handling removes it
// on SIGINT/SIGTERM/SIGHUP/SIGQUIT and on a crash (see remove_registered_temporaries).
// A symbolic link is followed, through a chain of links, relative targets read from the link's own
// folder: the file it points to is written (created if it does not exist yet), the link stays. A link
// into a folder that does not exist, or a loop of links, is an IoError naming the link. Targets for
// which writes_in_place() holds are refused (IoError).
class AtomicFile {
 public:
  explicit AtomicFile(const std::string& path);  // throws IoError naming the file
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  const std::string& path() const { return path_; }  // the file written: a symbolic link's target
  const std::string& temp_path() const { return temp_; }
  int fd() const { return fd_; }
  // Closes the descriptor (for writers such as HDF5 that reopen temp_path() themselves).
  void close_fd();
  // fsyncs and closes the descriptor: the data is on disk, commit() only renames (OutputSet).
  void sync_and_close();
  // fsyncs (if still open), closes and renames onto path(). Throws IoError naming the file.
  void commit();

  // Commits `files` together (each one's sync_and_close first). The renames run while the registry of
  // temporaries is held, so a termination signal takes effect either before the first (every
  // temporary removed, no name changed) or after the last (all of them under their names). A rename
  // that fails puts back the ones already made, in reverse: a name that held a file holds that file
  // again (the rename swaps it with the temporary, renameat2 RENAME_EXCHANGE, where the file system
  // has that; on one without it, a name that held a file keeps the new one, and the message says so),
  // a name that held nothing holds nothing; then IoError naming the file. Finally the folders are
  // synced, so that after a power loss the names hold what the commit left. Killed with SIGKILL (or a
  // power loss) during the renames, the first k files are under their names and the rest as before;
  // the temporaries (`.NAME.PID.HEX.tmp`) stay and never have a final name.
  static void commit_together(const std::vector<AtomicFile*>& files);

 private:
  std::string path_, temp_;
  int fd_ = -1;
  struct RegistryNode* node_ = nullptr;  // in the registry of temporaries
  bool committed_ = false;
};

// A buffered byte sink: stdout for "-", a device or FIFO written in place, else a file through
// AtomicFile.
class ByteSink {
 public:
  explicit ByteSink(const std::string& path);  // throws IoError naming the file
  ~ByteSink();
  ByteSink(const ByteSink&) = delete;
  ByteSink& operator=(const ByteSink&) = delete;
  const std::string& name() const { return name_; }
  void write(const void* data, std::size_t n);
  void write(const std::string& s) { write(s.data(), s.size()); }
  // Hands the buffered bytes to the file or pipe now (streaming outputs, one result at a time).
  void flush();
  // Flushes; for files, commits (renames onto the final name). Without commit() nothing appears.
  void commit();
  // Flushes and, for a file, syncs and closes its temporary file (no write may follow): the data is
  // on disk and commit() only renames, so outputs that appear together need not hold a descriptor
  // each until then, nor the 1 MiB buffer (released here).
  void finish();
  // Commits `sinks` together (AtomicFile::commit_together for the files among them; the others, stdout
  // and devices, are flushed first). Throws IoError naming the file.
  static void commit_together(const std::vector<std::unique_ptr<ByteSink>>& sinks);

 private:
  std::string path_, name_;
  std::unique_ptr<AtomicFile> file_;
  int fd_ = -1;
  bool owns_fd_ = false;  // a device or FIFO opened in place
  std::vector<std::uint8_t> buf_;
};

// The file outputs of one run, which appear together or not at all (docs/design.md sec. 7: a failed run
// leaves none of its outputs). write() puts each file's bytes in a temporary file beside it
// (AtomicFile) at once; "-" and in-place targets (devices, FIFOs) are held here. commit() writes the
// held ones, then renames every temporary file onto its name, in the order written. Destroyed without
// commit() (an error, an exception), the temporary files are removed, nothing is written to stdout,
// and every folder create_folder() made is removed again (when empty).
class OutputSet {
 public:
  OutputSet() = default;
  ~OutputSet();
  OutputSet(const OutputSet&) = delete;
  OutputSet& operator=(const OutputSet&) = delete;
  // Throws IoError naming the file (a folder, a temporary file that cannot be created, ENOSPC).
  void write(const std::string& path, const void* data, std::size_t n);
  void write(const std::string& path, const std::string& bytes) { write(path, bytes.data(), bytes.size()); }
  // Creates `dir` and its missing parents; IoError naming the folder if that fails.
  void create_folder(const std::string& dir);
  // Writes the held outputs, then renames the files into place together (AtomicFile::commit_together:
  // a signal comes before the first rename or after the last; a failed rename puts back the ones
  // made). Throws IoError naming the file.
  void commit();

 private:
  struct Held {
    std::string path;
    std::vector<std::uint8_t> bytes;
  };
  std::vector<std::unique_ptr<AtomicFile>> files_;
  std::vector<Held> held_;
  std::vector<std::string> created_;           // folders made here, outermost first
  std::vector<struct RegistryNode*> folders_;  // their entries in the registry of temporaries
  bool committed_ = false;
};

// Writes all of `data` to `fd`, retrying on EINTR; throws IoError naming `name` (ENOSPC, EPIPE, ...).
void write_fd(int fd, const void* data, std::size_t n, const std::string& name);

// CRC-32 (zlib / ISO-HDLC polynomial, as Python's zlib.crc32) of `crc`'s data followed by n more bytes;
// start with crc = 0. Used by every checksummed binary format.
std::uint32_t crc32_update(std::uint32_t crc, const void* data, std::size_t n);

// The registry of temporaries holds the temporary path of every live AtomicFile and the folders an
// OutputSet made and has not committed, any number of them (a node each, allocated when the file or
// folder is made). Removes them all: unlink(2) of the files, then rmdir(2) of the folders, innermost
// first (only empty ones go). With `hold`, the registry stays locked afterwards, so that no temporary
// is created and no commit renames anything until the process ends (the CLI's signal thread, which
// then ends it). Allocates nothing.
void remove_registered_temporaries(bool hold) noexcept;
// The same from a crash signal's handler (SIGSEGV, SIGBUS, ...), where other threads may be changing
// the registry: waits up to 10 s for it (a rename loop of another thread holds it; never when this
// thread holds it, the crash being inside a change of it: then nothing is removed), removes, and keeps
// it locked. Uses only async-signal-safe calls and atomics.
void remove_registered_temporaries_after_crash() noexcept;

}  // namespace vpr::io
