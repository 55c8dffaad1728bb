// SPDX-License-Identifier: MIT
#pragma once
/// Implementation helpers of the text formats: locale-independent number parsing and shortest
/// round-trip formatting (std::from_chars / std::to_chars), lines and tokens with line numbers.
/// Not part of the public API.
#include <fastlo/io/error.hpp>

#include <charconv>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>
#include <string_view>
#include <system_error>
#include <type_traits>

namespace fastlo::io::detail {

inline bool is_space(char c) {
  return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
}

inline std::string_view trim(std::string_view s) {
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

/// A token for an error message: at most 40 characters, non-printable bytes shown as '?'.
inline std::string quote_token(std::string_view tok) {
  std::string s = "'";
  for (std::size_t i = 0; i < tok.size() && i < 40; ++i) {
    const unsigned char c = static_cast<unsigned char>(tok[i]);
    s += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
  }
  if (tok.size() > 40) s += "...";
  return s + "'";
}

/// The value of a decimal token that std::from_chars found out of range: +-inf when its
/// magnitude is above the type's range, +-0 when below.
template <class T>
T out_of_range_value(const char* b, const char* e) {
  const bool neg = b != e && *b == '-';
  const char* p = b + (neg ? 1 : 0);
  auto digit = [&](const char* q) { return q != e && *q >= '0' && *q <= '9'; };
  constexpr long kCap = 1L << 40;
  long mag = 0;  // decimal exponent of the first nonzero digit, before the exponent part
  bool nonzero = false;
  for (; digit(p); ++p) {
    if (nonzero) {
      if (mag < kCap) ++mag;
    } else if (*p != '0') {
      nonzero = true;
    }
  }
  if (p != e && *p == '.') {
    ++p;
    for (; digit(p); ++p) {
      if (nonzero) continue;
      if (*p != '0') nonzero = true;
      if (mag > -kCap) --mag;
    }
  }
  long ex = 0;
  if (p != e && (*p == 'e' || *p == 'E')) {
    ++p;
    bool eneg = false;
    if (p != e && (*p == '-' || *p == '+')) eneg = *p++ == '-';
    for (; digit(p); ++p)
      if (ex < kCap) ex = ex * 10 + (*p - '0');
    if (eneg) ex = -ex;
  }
  const T v = (nonzero && mag + ex > 0) ? std::numeric_limits<T>::infinity() : T(0);
  return neg ? -v : v;
}

/// Parses a whole token as a float or double, as decimal ("1", "-2.5e-3", ".5", "inf", "nan"),
/// independent of the C locale. One leading '+' is accepted. Values beyond the type's range
/// become +-inf, values below its smallest subnormal +-0. False when the token is not a number.
template <class T>
bool parse_real(std::string_view tok, T& out) {
  static_assert(std::is_floating_point_v<T>);
  const char* b = tok.data();
  const char* e = b + tok.size();
  if (b != e && *b == '+') {
    ++b;
    if (b == e || *b == '-' || *b == '+') return false;
  }
  if (b == e) return false;
#if defined(__cpp_lib_to_chars)
  const auto r = std::from_chars(b, e, out);
  if (r.ptr != e) return false;
  if (r.ec == std::errc()) return true;
  if (r.ec != std::errc::result_out_of_range) return false;
  out = out_of_range_value<T>(b, e);
  return true;
#else
  // Fallback for standard libraries without floating-point from_chars (uses the C locale).
  char buf[128];
  std::string big;
  const std::size_t n = static_cast<std::size_t>(e - b);
  const char* s = buf;
  if (n < sizeof buf) {
    std::memcpy(buf, b, n);
    buf[n] = '\0';
  } else {
    big.assign(b, n);
    s = big.c_str();
  }
  char* end = nullptr;
  const double d = std::strtod(s, &end);
  if (end != s + n) return false;
  out = static_cast<T>(d);
  return true;
#endif
}

/// Parses a whole token as a decimal integer (optional sign). False when it is not one or does
/// not fit.
template <class I>
bool parse_int(std::string_view tok, I& out) {
  const char* b = tok.data();
  const char* e = b + tok.size();
  if (b != e && *b == '+') {
    ++b;
    if (b == e || *b == '-' || *b == '+') return false;
  }
  const auto r = std::from_chars(b, e, out);
  return r.ec == std::errc() && r.ptr == e;
}

/// Appends the shortest decimal text that reads back as exactly v.
template <class T>
void append_real(std::string& s, T v) {
  static_assert(std::is_floating_point_v<T>);
  char buf[64];
#if defined(__cpp_lib_to_chars)
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  s.append(buf, r.ptr);
#else
  const int n = std::snprintf(buf, sizeof buf, "%.*g",
                              std::numeric_limits<T>::max_digits10, static_cast<double>(v));
  s.append(buf, static_cast<std::size_t>(n));
#endif
}

template <class I>
void append_int(std::string& s, I v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  s.append(buf, r.ptr);
}

/// Splits text into lines ('\n', with an optional '\r' before it), numbered from 1.
class Lines {
 public:
  explicit Lines(std::string_view text) : text_(text) {}
  bool next(std::string_view& line) {
    if (pos_ >= text_.size()) return false;
    std::size_t end = text_.find('\n', pos_);
    if (end == std::string_view::npos) end = text_.size();
    line = text_.substr(pos_, end - pos_);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos_ = end + 1;
    ++number_;
    return true;
  }
  std::size_t number() const { return number_; }
  /// Byte offset just past the last line returned.
  std::size_t offset() const { return pos_ < text_.size() ? pos_ : text_.size(); }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  std::size_t number_ = 0;
};

/// Whitespace-separated tokens of a string, keeping count of the line they are on.
class Tokens {
 public:
  explicit Tokens(std::string_view text, std::size_t first_line = 1)
      : text_(text), line_(first_line), token_line_(first_line - 1) {}
  bool next(std::string_view& tok) {
    while (pos_ < text_.size() && is_space(text_[pos_])) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= text_.size()) return false;
    const std::size_t start = pos_;
    while (pos_ < text_.size() && !is_space(text_[pos_])) ++pos_;
    tok = text_.substr(start, pos_ - start);
    token_line_ = line_;
    return true;
  }
  /// The line of the last token returned (first_line - 1 before the first).
  std::size_t line() const { return token_line_; }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  std::size_t line_;
  std::size_t token_line_;
};

/// True for lines with nothing to parse: blank, or a comment starting with '#'.
inline bool is_blank_or_comment(std::string_view line) {
  line = trim(line);
  return line.empty() || line.front() == '#';
}

/// Parses every token of a line as a double into out[0..max). Returns how many tokens the line
/// has (which may exceed max). Throws IoError naming the line when a token is not a number.
inline std::size_t parse_line_numbers(std::string_view line, double* out, std::size_t max,
                                      const std::filesystem::path& name, std::size_t line_no) {
  Tokens toks(line);
  std::string_view tok;
  std::size_t n = 0;
  while (toks.next(tok)) {
    double v = 0.0;
    if (!parse_real(tok, v))
      fail(name, "line " + std::to_string(line_no) + ": " + quote_token(tok) + " is not a number");
    if (n < max) out[n] = v;
    ++n;
  }
  return n;
}

}  // namespace fastlo::io::detail
