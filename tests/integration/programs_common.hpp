// SPDX-License-Identifier: MIT
#pragma once
/// Running the example programs from tests: locate the binary, run it with std::system
/// (stdout and stderr to files), read back what it printed.
#include <catch2/catch.hpp>

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace fastlo_test {

/// <build>/examples/<name>, or empty when it was not built.
inline std::filesystem::path example_binary(const std::string& name) {
  const std::filesystem::path p = std::filesystem::path(FASTLO_EXAMPLES_BIN_DIR) / name;
  return std::filesystem::exists(p) ? p : std::filesystem::path{};
}

inline std::string quote(const std::filesystem::path& p) { return "'" + p.string() + "'"; }

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct ProgramRun {
  int exit_code = -1;
  std::string out, err;
};

/// Runs "<binary> <args>" in directory cwd; stdout/stderr are captured through files in cwd.
inline ProgramRun run_program(const std::filesystem::path& binary, const std::string& args,
                              const std::filesystem::path& cwd) {
  const std::filesystem::path out = cwd / "stdout.txt", err = cwd / "stderr.txt";
  const std::string cmd = "cd " + quote(cwd) + " && " + quote(binary) + " " + args + " >" +
                          quote(out) + " 2>" + quote(err);
  const int status = std::system(cmd.c_str());
  ProgramRun r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

}  // namespace fastlo_test

/// Skip the rest of a test case when an example program was not built.
#define FASTLO_REQUIRE_PROGRAM(var, name)                                                 \
  const std::filesystem::path var = ::fastlo_test::example_binary(name);                 \
  if (var.empty()) {                                                                      \
    WARN("SKIPPED: example program '" << (name) << "' not built in " FASTLO_EXAMPLES_BIN_DIR); \
    return;                                                                               \
  }
