// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Files: the one whole-file reader, the one atomic writer (whole content or streamed)
/// and positional reads of large files. Every icestab reader and writer of files goes through
/// these; none is thread-safe on one object, distinct objects may be used from any thread.

#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>

namespace icestab {

/// A file that could not be read or written. what() names the path and the system's reason.
class FileError : public std::runtime_error {
 public:
  FileError(const std::string& what, bool missing) : std::runtime_error(what), missing_(missing) {}
  /// True when the file (or a folder on its path) does not exist; false for every other reason
  /// (permissions, a folder where a file was expected, I/O error, disk full).
  bool missing() const { return missing_; }

 private:
  bool missing_;
};

/// An owned file descriptor, closed when destroyed; movable, not copyable (so neither are the
/// classes that hold one).
class FileDescriptor {
 public:
  FileDescriptor() = default;
  explicit FileDescriptor(int fd) : fd_(fd) {}
  FileDescriptor(FileDescriptor&& other) noexcept : fd_(other.Release()) {}
  FileDescriptor& operator=(FileDescriptor&& other) noexcept;
  ~FileDescriptor();

  int get() const { return fd_; }
  bool ok() const { return fd_ >= 0; }
  /// Closes now: 0, or -1 with errno set. Closed either way.
  int Close();

 private:
  int Release();
  int fd_ = -1;
};

/// The whole content of `path`, bytes as stored.
/// Throws FileError: "cannot read PATH: no such file" (missing() true) or "cannot read PATH:
/// REASON" (missing() false).
std::string ReadFile(const std::filesystem::path& path);

/// A file written through PATH.tmp in the same folder: Write appends (buffered, flushed every
/// MiB), Commit fsyncs and renames the temporary file over PATH, so a reader never sees a
/// half-written file. Destroyed without Commit, it removes the temporary file and leaves PATH as
/// it was. Throws FileError with the path and the system's reason (" (disk full)" added for
/// ENOSPC) from the constructor, Write and Commit.
class AtomicFile {
 public:
  /// Creates the missing folders of `path` and opens PATH.tmp (truncated).
  explicit AtomicFile(const std::filesystem::path& path);
  ~AtomicFile();  ///< removes the temporary file unless committed

  void Write(std::string_view bytes);
  /// Flushes, fsyncs, closes and renames. Call once; nothing may be written after it.
  void Commit();

 private:
  void Flush();
  std::filesystem::path path_, tmp_;
  FileDescriptor fd_;
  std::string buffer_;
  bool committed_ = false;
};

/// Writes `content` to `path` atomically (AtomicFile: temporary file, fsync, rename; missing
/// folders created). Throws FileError with the path and the system's reason.
void WriteFileAtomic(const std::filesystem::path& path, std::string_view content);

/// Positional reads of a file without loading it (pread). A missing or unreadable file gives
/// ok() false; reads never move a shared offset, so one reader serves several readers in turn.
class PositionalFile {
 public:
  explicit PositionalFile(const std::filesystem::path& path);

  bool ok() const { return fd_.ok(); }
  /// Size in bytes (0 when not ok()).
  std::uint64_t size() const;
  /// Reads exactly n bytes at `offset` into *out (resized to n); false when the file is shorter
  /// or a read fails.
  bool Read(std::uint64_t offset, std::size_t n, std::string* out) const;

 private:
  FileDescriptor fd_;
};

/// Creates a new folder PREFIX.XXXXXX (a unique name, mkdtemp) in the system's temporary folder
/// and returns its path: a place of its own for each test program and run. Throws FileError.
std::filesystem::path MakeUniqueTempFolder(std::string_view prefix);

/// Writes all n bytes to the open descriptor `fd` (retrying short writes and EINTR). Throws
/// FileError "cannot write PATH: REASON" (" (disk full)" added for ENOSPC); `path` names the
/// file in the message.
void WriteAll(int fd, const char* data, std::size_t n, const std::filesystem::path& path);

}  // namespace icestab
