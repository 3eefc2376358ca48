#include <catch2/catch.hpp>

#include <filesystem>
#include <memory>
#include <vector>

#include <vpr/core/error.hpp>
#include <vpr/io/byte_io.hpp>

#include "../memory_probe.hpp"
#include "testdata.hpp"

using namespace vpr;
namespace fs = std::filesystem;

TEST_CASE("an atomic file appears only when committed", "[byte_io]") {
  test::TempDir dir;
  const std::string target = dir.file("out.bin");
  {
    io::ByteSink sink(target);
    sink.write("hello");
    CHECK_FALSE(fs::exists(target));
  }  // destroyed without commit
  CHECK_FALSE(fs::exists(target));
  CHECK(fs::is_empty(dir.path()));  // the temporary file is gone too

  {
    io::ByteSink sink(target);
    sink.write(std::string(3 << 20, 'x'));  // larger than the buffer
    sink.write("end");
    sink.commit();
  }
  CHECK(fs::file_size(target) == (3u << 20) + 3);
  CHECK(test::read_file(target).substr((3u << 20)) == "end");
  CHECK(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()) == 1);
}

TEST_CASE("a finished atomic file holds no descriptor and still appears only when committed", "[byte_io]") {
  test::TempDir dir;
  const std::string target = dir.file("out.bin");
  const auto open_fds = [] {
    return std::distance(fs::directory_iterator("/proc/self/fd"), fs::directory_iterator());
  };
  {
    const auto before = open_fds();
    io::ByteSink sink(target);
    CHECK(open_fds() == before + 1);
    sink.write("held");
    sink.finish();
    CHECK(open_fds() == before);
    CHECK_FALSE(fs::exists(target));
    CHECK(fs::file_size(fs::directory_iterator(dir.path())->path()) == 4);  // the temporary, flushed
  }  // destroyed without commit
  CHECK(fs::is_empty(dir.path()));
  {
    io::ByteSink sink(target);
    sink.write("done");
    sink.finish();
    sink.commit();
  }
  CHECK(test::read_file(target) == "done");
  CHECK(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()) == 1);
}

TEST_CASE("an atomic file replaces an existing target only on commit", "[byte_io]") {
  test::TempDir dir;
  const std::string target = dir.file("t.txt");
  test::write_file(target, "old");
  {
    io::ByteSink sink(target);
    sink.write("new");
  }
  CHECK(test::read_file(target) == "old");
  {
    io::ByteSink sink(target);
    sink.write("new");
    sink.commit();
  }
  CHECK(test::read_file(target) == "new");
}

TEST_CASE("the signal handler's cleanup removes every live temporary and uncommitted folder", "[byte_io]") {
  test::TempDir dir;
  std::vector<std::unique_ptr<io::AtomicFile>> files;
  for (int i = 0; i < 300; ++i) files.push_back(std::make_unique<io::AtomicFile>(dir.file(std::to_string(i) + ".x")));
  io::OutputSet set;
  set.create_folder(dir.file("made/deeper"));
  set.write(dir.file("made/deeper/m"), "m");
  for (const auto& f : files) REQUIRE(fs::exists(f->temp_path()));
  io::remove_registered_temporaries(false);
  CHECK(fs::is_empty(dir.path()));  // 300 temporaries (more than any fixed table), the set's file and folders
  // A committed set leaves nothing registered: a later cleanup keeps its file and folder.
  files.clear();
  {
    io::OutputSet kept;
    kept.create_folder(dir.file("kept"));
    kept.write(dir.file("kept/k"), "k");
    kept.commit();
  }
  io::remove_registered_temporaries(false);
  CHECK(test::read_file(dir.file("kept/k")) == "k");
}

TEST_CASE("files committed together: a failed rename puts back the ones made before it", "[byte_io][output_set]") {
  test::TempDir dir;
  fs::create_directories(dir.path() / "a");
  fs::create_directories(dir.path() / "b");
  test::write_file(dir.file("a/1"), "old 1");
  {
    io::OutputSet set;
    set.write(dir.file("a/1"), "new 1");  // replaces a file
    set.write(dir.file("a/2"), "new 2");  // a new name
    set.write(dir.file("b/3"), "new 3");
    fs::remove_all(dir.path() / "b");  // its temporary with it: the third rename fails
    CHECK_THROWS_WITH(set.commit(), Catch::Contains("b/3: cannot rename the temporary file into place") &&
                                        Catch::Contains("the 2 file(s) of this commit renamed before it are put back"));
  }
  CHECK(test::read_file(dir.file("a/1")) == "old 1");
  CHECK_FALSE(fs::exists(dir.file("a/2")));
  CHECK(std::distance(fs::directory_iterator(dir.path() / "a"), fs::directory_iterator()) == 1);  // no temporary
  // Committed together: the previous file is replaced and nothing else is left beside it.
  {
    std::vector<std::unique_ptr<io::ByteSink>> sinks;
    for (const char* name : {"a/1", "a/2"}) {
      sinks.push_back(std::make_unique<io::ByteSink>(dir.file(name)));
      sinks.back()->write(std::string("newer ") + name);
      sinks.back()->finish();
    }
    io::ByteSink::commit_together(sinks);
  }
  CHECK(test::read_file(dir.file("a/1")) == "newer a/1");
  CHECK(test::read_file(dir.file("a/2")) == "newer a/2");
  CHECK(std::distance(fs::directory_iterator(dir.path() / "a"), fs::directory_iterator()) == 2);
}

TEST_CASE("a finished sink keeps no write buffer: outputs held until a common commit cost no memory each",
          "[byte_io][memory]") {
  test::TempDir dir;
  const auto probe = test::probe_memory([&] {
    std::vector<std::unique_ptr<io::ByteSink>> sinks;
    const std::string chunk(1000, 'x');
    for (int i = 0; i < 24; ++i) {
      sinks.push_back(std::make_unique<io::ByteSink>(dir.file(std::to_string(i) + ".s")));
      for (int k = 0; k < 1000; ++k) sinks.back()->write(chunk);  // fills the 1 MiB buffer
      sinks.back()->finish();
    }
    io::ByteSink::commit_together(sinks);
  });
  REQUIRE(probe.outcome == test::MemoryProbe::Outcome::returned);
  if (test::kMemoryMeasurable) CHECK(probe.peak_growth < (8U << 20));  // 24 buffers of 1 MiB kept: 25 MiB
  CHECK(fs::file_size(dir.file("23.s")) == 1000000);
}

TEST_CASE("errors name the file", "[byte_io]") {
  CHECK_THROWS_WITH(io::ByteSource("/nonexistent/file.vprs"), Catch::Contains("/nonexistent/file.vprs"));
  CHECK_THROWS_AS(io::ByteSink("/nonexistent-dir/out.vprs"), IoError);
  test::TempDir dir;
  CHECK_THROWS_WITH(io::ByteSource(dir.path().string()), Catch::Contains("directory"));
}

TEST_CASE("sources peek, read lines and report truncation", "[byte_io]") {
  test::TempDir dir;
  const std::string path = dir.file("lines.txt");
  test::write_file(path, "first\r\nsecond\n\nlast");
  io::ByteSource src(path);
  CHECK(std::string(reinterpret_cast<const char*>(src.peek(5).data()), 5) == "first");
  io::LineReader lines(src);
  std::string line;
  REQUIRE(lines.next(line));
  CHECK(line == "first");
  REQUIRE(lines.next(line));
  CHECK(line == "second");
  REQUIRE(lines.next(line));
  CHECK(line.empty());
  REQUIRE(lines.next(line));
  CHECK(line == "last");
  CHECK(lines.line_number() == 4);
  CHECK_FALSE(lines.next(line));

  io::ByteSource again(path);
  char buf[64];
  CHECK_THROWS_AS(again.read_exact(buf, sizeof buf, "a thing"), TruncatedError);
  CHECK(io::display_name("-", false) == "stdin");
  CHECK(io::display_name("-", true) == "stdout");
}

TEST_CASE("the line reader bounds every line and detects a cut last line", "[byte_io][limits]") {
  const auto source = [](const std::string& text) {
    return io::ByteSource(io::ByteSource::InMemory{}, text, "mem.txt");
  };
  std::string line;
  SECTION("a line of exactly the limit reads, one byte more fails naming the line") {
    auto src = source("ab\n" + std::string(8, 'x') + "\n" + std::string(9, 'y') + "\n");
    io::LineReader lines(src, 8);
    REQUIRE(lines.next(line));
    REQUIRE(lines.next(line));
    CHECK(line == std::string(8, 'x'));
    CHECK_THROWS_AS(lines.next(line), FormatError);
    auto again = source("ab\n" + std::string(8, 'x') + "\n" + std::string(9, 'y') + "\n");
    io::LineReader lines2(again, 8);
    lines2.next(line);
    lines2.next(line);
    CHECK_THROWS_WITH(lines2.next(line), Catch::Contains("mem.txt: line 3: the line is longer than 8 bytes"));
  }
  SECTION("complete: a last line without its line end was cut off") {
    auto src = source("a\nbcd");
    io::LineReader lines(src, io::kMaxLineBytes, true);
    REQUIRE(lines.next(line));
    CHECK_THROWS_AS(lines.next(line), TruncatedError);
    auto src2 = source("a\nbcd");
    io::LineReader lines2(src2, io::kMaxLineBytes, true);
    lines2.next(line);
    CHECK_THROWS_WITH(lines2.next(line),
                      Catch::Contains("mem.txt: truncated: the last line (line 2, 3 bytes) has no line end"));
    auto empty = source("");
    io::LineReader none(empty, io::kMaxLineBytes, true);
    CHECK_FALSE(none.next(line));
  }
  SECTION("/dev/zero (one endless line) fails at the limit, not at the end of memory") {
    io::ByteSource zero("/dev/zero");
    io::LineReader lines(zero);
    CHECK_THROWS_WITH(lines.next(line), Catch::Contains("/dev/zero: line 1: the line is longer than 1048576 bytes"));
    CHECK(zero.offset() <= io::kMaxLineBytes + 1);
  }
}

TEST_CASE("devices and FIFOs are written in place, never replaced", "[byte_io]") {
  REQUIRE(fs::is_character_file("/dev/null"));
  CHECK(io::writes_in_place("-"));
  CHECK(io::writes_in_place("/dev/null"));
  CHECK_THROWS_AS(io::AtomicFile("/dev/null"), IoError);
  {
    io::ByteSink sink("/dev/null");
    sink.write(std::string(3 << 20, 'x'));
    sink.commit();
  }
  CHECK(fs::is_character_file("/dev/null"));
  test::TempDir dir;
  CHECK_FALSE(io::writes_in_place(dir.file("new.vprs")));
  test::write_file(dir.file("old.vprs"), "x");
  CHECK_FALSE(io::writes_in_place(dir.file("old.vprs")));
}

TEST_CASE("a symbolic link is followed: its target is replaced, the link stays", "[byte_io]") {
  test::TempDir dir;
  fs::create_directory(dir.path() / "real");
  test::write_file(dir.file("real/set.vprs"), "old");
  fs::create_symlink(dir.path() / "real" / "set.vprs", dir.path() / "link.vprs");
  {
    io::ByteSink sink(dir.file("link.vprs"));
    sink.write("new");
    sink.commit();
  }
  CHECK(fs::is_symlink(dir.path() / "link.vprs"));
  CHECK(test::read_file(dir.file("real/set.vprs")) == "new");
  CHECK(std::distance(fs::directory_iterator(dir.path() / "real"), fs::directory_iterator()) == 1);
}

TEST_CASE("a symbolic link to a file that does not exist yet: the file is created, the link stays",
          "[byte_io][symlink]") {
  test::TempDir dir;
  fs::create_directory(dir.path() / "real");
  fs::create_directory(dir.path() / "links");
  const auto write = [](const std::string& path, const std::string& text) {
    io::ByteSink sink(path);
    sink.write(text);
    sink.commit();
  };
  // A relative target is read from the link's folder, not the working directory.
  fs::create_symlink("../real/new.vprs", dir.path() / "links" / "rel.vprs");
  write(dir.file("links/rel.vprs"), "one");
  CHECK(fs::is_symlink(dir.path() / "links" / "rel.vprs"));
  CHECK(test::read_file(dir.file("real/new.vprs")) == "one");
  // A chain of links, the last one dangling.
  fs::create_symlink(dir.path() / "real" / "end.vprs", dir.path() / "links" / "b");
  fs::create_symlink("b", dir.path() / "links" / "a");
  write(dir.file("links/a"), "two");
  CHECK(fs::is_symlink(dir.path() / "links" / "a"));
  CHECK(fs::is_symlink(dir.path() / "links" / "b"));
  CHECK(test::read_file(dir.file("real/end.vprs")) == "two");
  CHECK(std::distance(fs::directory_iterator(dir.path() / "real"), fs::directory_iterator()) == 2);
  CHECK(std::distance(fs::directory_iterator(dir.path() / "links"), fs::directory_iterator()) == 3);
  // A link into a folder that does not exist, and a loop of links: IoErrors naming the link.
  fs::create_symlink(dir.path() / "missing" / "x.vprs", dir.path() / "links" / "nowhere");
  CHECK_THROWS_WITH(io::ByteSink(dir.file("links/nowhere")),
                    Catch::Contains("links/nowhere: is a symbolic link to ") && Catch::Contains("whose folder does not exist"));
  CHECK(fs::is_symlink(dir.path() / "links" / "nowhere"));
  fs::create_symlink("loop2", dir.path() / "links" / "loop1");
  fs::create_symlink("loop1", dir.path() / "links" / "loop2");
  CHECK_THROWS_AS(io::ByteSink(dir.file("links/loop1")), IoError);
  // OutputSet's files follow links in the same way.
  fs::create_symlink("../real/set.txt", dir.path() / "links" / "set.txt");
  {
    io::OutputSet set;
    set.write(dir.file("links/set.txt"), "three");
    set.commit();
  }
  CHECK(fs::is_symlink(dir.path() / "links" / "set.txt"));
  CHECK(test::read_file(dir.file("real/set.txt")) == "three");
}

TEST_CASE("an output set commits all of its files or none", "[byte_io][output_set]") {
  test::TempDir dir;
  const std::string a = dir.file("a.txt"), b = dir.file("sub/deeper/b.txt");
  test::write_file(a, "old");
  {
    io::OutputSet set;
    set.write(a, "new a");
    set.create_folder(dir.file("sub/deeper"));
    set.write(b, std::string("new b"));
    CHECK(test::read_file(a) == "old");  // nothing appears before commit
    CHECK_FALSE(fs::exists(b));
    CHECK_THROWS_AS(set.write(dir.file("missing/c.txt"), "c"), IoError);  // the run fails here
  }
  CHECK(test::read_file(a) == "old");        // an earlier run's file is unchanged
  CHECK_FALSE(fs::exists(dir.file("sub")));  // the folders it made are gone
  std::size_t entries = 0;
  for (const auto& e : fs::directory_iterator(dir.path())) entries += e.path().filename() == "a.txt" ? 0U : 1U;
  CHECK(entries == 0);  // and no temporary

  {
    io::OutputSet set;
    set.create_folder(dir.file("sub/deeper"));
    set.write(a, "new a");
    set.write(b, "new b");
    set.commit();
  }
  CHECK(test::read_file(a) == "new a");
  CHECK(test::read_file(b) == "new b");
}

TEST_CASE("an output set keeps folders that existed and what they hold", "[byte_io][output_set]") {
  test::TempDir dir;
  fs::create_directories(dir.path() / "kept");
  test::write_file(dir.file("kept/mine.txt"), "mine");
  {
    io::OutputSet set;
    set.create_folder(dir.file("kept/new"));
    set.write(dir.file("kept/new/x"), "x");
  }
  CHECK(fs::exists(dir.file("kept/mine.txt")));
  CHECK_FALSE(fs::exists(dir.file("kept/new")));
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path() / "kept")) ++entries;
  CHECK(entries == 1);
  // A folder that cannot be made (a file is in the way) is an IoError naming it.
  io::OutputSet set;
  CHECK_THROWS_WITH(set.create_folder(dir.file("kept/mine.txt/sub")), Catch::Contains("kept/mine.txt/sub"));
}
