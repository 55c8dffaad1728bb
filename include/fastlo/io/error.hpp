// SPDX-License-Identifier: MIT
#pragma once
/// The one exception the readers and writers throw.
///
/// Every failure to read or write a file, and every malformed input, throws IoError; its message
/// is "<path>: <problem>", and the problem names the byte offset, line number or field where one
/// applies. Buffer parsers (parse_*) use the name they are given in place of the path.
#include <filesystem>
#include <stdexcept>
#include <string>
#include <utility>

namespace fastlo::io {

class IoError : public std::runtime_error {
 public:
  IoError(std::filesystem::path path, const std::string& problem)
      : std::runtime_error(path.string() + ": " + problem), path_(std::move(path)) {}
  /// The file (or buffer name) the error is about.
  const std::filesystem::path& path() const noexcept { return path_; }

 private:
  std::filesystem::path path_;
};

namespace detail {
[[noreturn]] inline void fail(const std::filesystem::path& path, const std::string& problem) {
  throw IoError(path, problem);
}
}  // namespace detail

}  // namespace fastlo::io
