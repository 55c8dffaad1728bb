// SPDX-License-Identifier: MIT
#pragma once
/// Internal invariant checks. FASTLO_ASSERT is active unless NDEBUG or FASTLO_NO_ASSERT is set;
/// it throws fastlo::InvariantError (library code never aborts or prints).
#include <stdexcept>
#include <string>

namespace fastlo {

/// Thrown when an internal invariant or a documented precondition does not hold.
class InvariantError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

namespace detail {
[[noreturn]] inline void assert_fail(const char* expr, const char* file, int line, const char* msg) {
  throw InvariantError(std::string("fastlo: ") + msg + " (" + expr + ") at " + file + ":" +
                       std::to_string(line));
}
}  // namespace detail
}  // namespace fastlo

#if defined(NDEBUG) || defined(FASTLO_NO_ASSERT)
#define FASTLO_ASSERT(expr, msg) ((void)0)
#else
#define FASTLO_ASSERT(expr, msg) \
  ((expr) ? (void)0 : ::fastlo::detail::assert_fail(#expr, __FILE__, __LINE__, msg))
#endif

/// Always-on precondition check for public entry points.
#define FASTLO_CHECK(expr, msg) \
  ((expr) ? (void)0 : ::fastlo::detail::assert_fail(#expr, __FILE__, __LINE__, msg))
