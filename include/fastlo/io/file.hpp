// SPDX-License-Identifier: MIT
#pragma once
/// Implementation helpers of the readers and writers: whole-file reads and writes through
/// <cstdio>, with errors that name the path. Not part of the public API.
#include <fastlo/io/error.hpp>

#include <cerrno>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <system_error>

namespace fastlo::io::detail {

inline std::string errno_message(int err) { return std::generic_category().message(err); }

/// An open C stream that closes itself.
class File {
 public:
  File(const std::filesystem::path& path, bool write) : path_(path) {
    std::error_code ec;
    if (!write && std::filesystem::is_directory(path, ec)) fail(path, "is a directory, not a file");
    errno = 0;
#ifdef _WIN32
    f_ = ::_wfopen(path.c_str(), write ? L"wb" : L"rb");
#else
    f_ = std::fopen(path.c_str(), write ? "wb" : "rb");
#endif
    if (!f_) {
      const int err = errno;
      if (!write && err == ENOENT) fail(path, "no such file");
      fail(path, std::string(write ? "cannot open for writing: " : "cannot open for reading: ") +
                     errno_message(err));
    }
  }
  File(const File&) = delete;
  File& operator=(const File&) = delete;
  ~File() {
    if (f_) std::fclose(f_);
  }

  /// The size of a regular file; false for pipes and other streams.
  bool regular_size(std::size_t& size) const {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path_, ec)) return false;
    const auto s = std::filesystem::file_size(path_, ec);
    if (ec) return false;
    size = static_cast<std::size_t>(s);
    return true;
  }

  /// Reads up to n bytes; fewer only at end of file. Throws on a read error.
  std::size_t read(char* dst, std::size_t n) {
    const std::size_t got = std::fread(dst, 1, n, f_);
    if (got < n && std::ferror(f_)) fail(path_, "read error: " + errno_message(errno));
    return got;
  }

  void write(std::string_view bytes) {
    if (!bytes.empty() && std::fwrite(bytes.data(), 1, bytes.size(), f_) != bytes.size())
      fail(path_, "write error: " + errno_message(errno));
  }

  /// Flushes and closes, reporting a failure (a full disk often shows only here).
  void close() {
    std::FILE* f = f_;
    f_ = nullptr;
    if (std::fclose(f) != 0) fail(path_, "write error on close: " + errno_message(errno));
  }

  void unbuffered() { std::setvbuf(f_, nullptr, _IONBF, 0); }

 private:
  std::filesystem::path path_;
  std::FILE* f_ = nullptr;
};

/// The bytes of a whole file, uninitialised storage filled by one fread for regular files.
class FileBytes {
 public:
  std::string_view view() const { return {data_.get(), size_}; }

  /// check_size(bytes) runs before the buffer of a regular file is allocated, and may throw.
  template <class CheckSize>
  static FileBytes read(const std::filesystem::path& path, CheckSize&& check_size) {
    File f(path, false);
    FileBytes b;
    std::size_t size = 0;
    if (f.regular_size(size)) {
      check_size(size);
      f.unbuffered();
      b.data_.reset(new char[size + 1]);
      b.size_ = f.read(b.data_.get(), size);
      if (b.size_ != size) fail(path, "file shrank while being read");
      return b;
    }
    std::size_t cap = 1 << 16;
    b.data_.reset(new char[cap]);
    for (;;) {
      b.size_ += f.read(b.data_.get() + b.size_, cap - b.size_);
      if (b.size_ < cap) return b;
      std::unique_ptr<char[]> bigger(new char[cap * 2]);
      std::memcpy(bigger.get(), b.data_.get(), b.size_);
      b.data_ = std::move(bigger);
      cap *= 2;
    }
  }
  static FileBytes read(const std::filesystem::path& path) {
    return read(path, [](std::size_t) {});
  }

 private:
  std::unique_ptr<char[]> data_;
  std::size_t size_ = 0;
};

inline void write_file(const std::filesystem::path& path, std::string_view bytes) {
  File f(path, true);
  f.write(bytes);
  f.close();
}

}  // namespace fastlo::io::detail
