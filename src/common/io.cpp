// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/common/io.hpp"

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <system_error>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace icestab {
namespace {

namespace fs = std::filesystem;

constexpr std::size_t kFlushBytes = std::size_t{1} << 20;

// "cannot VERB PATH: REASON", the reason taken from errno.
[[noreturn]] void ThrowErrno(const char* verb, const fs::path& path, int error) {
  const bool missing = error == ENOENT || error == ENOTDIR;
  std::string what = std::string("cannot ") + verb + " " + path.string() + ": " +
                     (error == ENOENT ? std::string("no such file") : std::strerror(error));
  if (error == ENOSPC) what += " (disk full)";
  throw FileError(what, missing);
}

}  // namespace

std::string ReadFile(const fs::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) ThrowErrno("read", path, errno);
  std::string out;
  struct stat st{};
  if (::fstat(fd, &st) == 0 && st.st_size > 0) out.reserve(static_cast<std::size_t>(st.st_size));
  char buffer[1 << 16];
  for (;;) {
    const ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int error = errno;
      ::close(fd);
      ThrowErrno("read", path, error);
    }
    if (n == 0) break;
    out.append(buffer, static_cast<std::size_t>(n));
  }
  ::close(fd);
  return out;
}

void WriteAll(int fd, const char* data, std::size_t n, const fs::path& path) {
  std::size_t done = 0;
  while (done < n) {
    const ssize_t w = ::write(fd, data + done, n - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      ThrowErrno("write", path, errno);
    }
    done += static_cast<std::size_t>(w);
  }
}

FileDescriptor& FileDescriptor::operator=(FileDescriptor&& other) noexcept {
  if (this != &other) {
    Close();
    fd_ = other.Release();
  }
  return *this;
}

FileDescriptor::~FileDescriptor() { Close(); }

int FileDescriptor::Release() {
  const int fd = fd_;
  fd_ = -1;
  return fd;
}

int FileDescriptor::Close() { return ok() ? ::close(Release()) : 0; }

AtomicFile::AtomicFile(const fs::path& path) : path_(path), tmp_(path.string() + ".tmp") {
  if (path.has_parent_path()) {
    std::error_code ec;
    fs::create_directories(path.parent_path(), ec);
    if (ec) {
      throw FileError("cannot create folder " + path.parent_path().string() + ": " +
                          ec.message(),
                      false);
    }
  }
  fd_ = FileDescriptor(::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644));
  if (!fd_.ok()) ThrowErrno("write", tmp_, errno);
}

AtomicFile::~AtomicFile() {
  if (committed_) return;
  fd_.Close();
  ::unlink(tmp_.c_str());
}

void AtomicFile::Write(std::string_view bytes) {
  if (buffer_.empty() && bytes.size() >= kFlushBytes) {  // large: no copy through the buffer
    WriteAll(fd_.get(), bytes.data(), bytes.size(), tmp_);
    return;
  }
  buffer_ += bytes;
  if (buffer_.size() >= kFlushBytes) Flush();
}

void AtomicFile::Flush() {
  WriteAll(fd_.get(), buffer_.data(), buffer_.size(), tmp_);
  buffer_.clear();
}

void AtomicFile::Commit() {
  Flush();
  if (::fsync(fd_.get()) != 0) ThrowErrno("flush", tmp_, errno);
  if (fd_.Close() != 0) ThrowErrno("flush", tmp_, errno);
  if (::rename(tmp_.c_str(), path_.c_str()) != 0) {
    throw FileError("cannot rename " + tmp_.string() + " to " + path_.string() + ": " +
                        std::strerror(errno),
                    false);
  }
  committed_ = true;
}

void WriteFileAtomic(const fs::path& path, std::string_view content) {
  AtomicFile file(path);
  file.Write(content);
  file.Commit();
}

fs::path MakeUniqueTempFolder(std::string_view prefix) {
  std::string pattern = (fs::temp_directory_path() / prefix).string() + ".XXXXXX";
  if (::mkdtemp(pattern.data()) == nullptr) ThrowErrno("create a folder", pattern, errno);
  return pattern;
}

PositionalFile::PositionalFile(const fs::path& path)
    : fd_(::open(path.c_str(), O_RDONLY | O_CLOEXEC)) {}

std::uint64_t PositionalFile::size() const {
  struct stat st{};
  return fd_.ok() && ::fstat(fd_.get(), &st) == 0 ? static_cast<std::uint64_t>(st.st_size) : 0;
}

bool PositionalFile::Read(std::uint64_t offset, std::size_t n, std::string* out) const {
  out->resize(n);
  std::size_t done = 0;
  while (done < n) {
    const ssize_t r =
        ::pread(fd_.get(), out->data() + done, n - done, static_cast<off_t>(offset + done));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    done += static_cast<std::size_t>(r);
  }
  return true;
}

}  // namespace icestab
