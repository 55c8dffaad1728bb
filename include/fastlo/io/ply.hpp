// SPDX-License-Identifier: MIT
#pragma once
/// PLY point clouds: ascii, binary_little_endian and binary_big_endian.
///
/// Only the `vertex` element is read. Its properties may come in any order and have any of the
/// PLY scalar types (char uchar short ushort int uint float double, and the aliases int8 uint8
/// int16 uint16 int32 uint32 float32 float64); list properties are skipped by their stored
/// lengths. Elements before the vertex element (rare) are skipped the same way; elements after
/// it (faces) are not read. x, y, z are required; intensity and per-point time come from the
/// field names in io/fields.hpp (integer time fields are nanoseconds, float ones seconds).
///
/// The header is checked against the file before anything is allocated: a vertex count above
/// ReadOptions::max_points, or more vertices than the bytes after the header can hold, throws
/// IoError, as do truncated data, unknown property types and malformed header lines.
#include <fastlo/io/error.hpp>
#include <fastlo/io/fields.hpp>
#include <fastlo/io/file.hpp>
#include <fastlo/io/options.hpp>
#include <fastlo/io/text.hpp>
#include <fastlo/point/types.hpp>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace fastlo::io {

namespace detail {

enum class PlyFormat { kAscii, kBinaryLittleEndian, kBinaryBigEndian };

struct PlyProperty {
  std::string name;
  Scalar type = Scalar::kF32;  // the item type for a list
  bool list = false;
  Scalar count_type = Scalar::kU8;
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> props;
};

struct PlyHeader {
  PlyFormat format = PlyFormat::kAscii;
  std::vector<PlyElement> elements;
  std::size_t data_offset = 0;  // first byte after "end_header\n"
  std::size_t lines = 0;        // header lines, so ascii data starts on line lines + 1
};

inline bool ply_scalar(std::string_view s, Scalar& out) {
  static constexpr struct {
    std::string_view name;
    Scalar type;
  } kTypes[] = {{"char", Scalar::kI8},     {"int8", Scalar::kI8},      {"uchar", Scalar::kU8},
                {"uint8", Scalar::kU8},    {"short", Scalar::kI16},    {"int16", Scalar::kI16},
                {"ushort", Scalar::kU16},  {"uint16", Scalar::kU16},   {"int", Scalar::kI32},
                {"int32", Scalar::kI32},   {"uint", Scalar::kU32},     {"uint32", Scalar::kU32},
                {"float", Scalar::kF32},   {"float32", Scalar::kF32},  {"double", Scalar::kF64},
                {"float64", Scalar::kF64}};
  for (const auto& t : kTypes)
    if (s == t.name) {
      out = t.type;
      return true;
    }
  return false;
}

inline PlyHeader parse_ply_header(std::string_view data, const std::filesystem::path& name) {
  PlyHeader h;
  Lines lines(data);
  std::string_view line;
  if (!lines.next(line) || trim(line) != "ply") fail(name, "not a PLY file (no 'ply' first line)");
  bool have_format = false;
  auto where = [&] { return "header line " + std::to_string(lines.number()) + ": "; };
  while (lines.next(line)) {
    Tokens toks(line);
    std::string_view w[6];
    std::size_t n = 0;
    for (std::string_view t; n < 6 && toks.next(t);) w[n++] = t;
    if (n == 0) continue;
    if (w[0] == "comment" || w[0] == "obj_info") continue;
    if (w[0] == "end_header") {
      if (!have_format) fail(name, where() + "no 'format' line before end_header");
      h.data_offset = lines.offset();
      h.lines = lines.number();
      return h;
    }
    std::string_view extra;
    const bool more = toks.next(extra);
    if (w[0] == "format") {
      if (n != 3 || more) fail(name, where() + "expected 'format <type> <version>'");
      if (w[1] == "ascii") h.format = PlyFormat::kAscii;
      else if (w[1] == "binary_little_endian") h.format = PlyFormat::kBinaryLittleEndian;
      else if (w[1] == "binary_big_endian") h.format = PlyFormat::kBinaryBigEndian;
      else fail(name, where() + "unknown format " + quote_token(w[1]));
      have_format = true;
    } else if (w[0] == "element") {
      PlyElement e;
      if (n != 3 || more || !parse_int(w[2], e.count))
        fail(name, where() + "expected 'element <name> <count>'");
      e.name = std::string(w[1]);
      h.elements.push_back(std::move(e));
    } else if (w[0] == "property") {
      if (h.elements.empty()) fail(name, where() + "property before any element");
      PlyProperty p;
      if (n >= 2 && w[1] == "list") {
        if (n != 5 || more) fail(name, where() + "expected 'property list <count type> <type> <name>'");
        p.list = true;
        p.name = std::string(w[4]);
        if (!ply_scalar(w[2], p.count_type) || !scalar_is_integer(p.count_type))
          fail(name, where() + "list property " + quote_token(w[4]) + " has unknown or non-integer "
                               "count type " + quote_token(w[2]));
        if (!ply_scalar(w[3], p.type))
          fail(name, where() + "list property " + quote_token(w[4]) + " has unknown type " +
                         quote_token(w[3]));
      } else {
        if (n != 3 || more) fail(name, where() + "expected 'property <type> <name>'");
        p.name = std::string(w[2]);
        if (!ply_scalar(w[1], p.type))
          fail(name, where() + "property " + quote_token(w[2]) + " has unknown type " + quote_token(w[1]));
      }
      h.elements.back().props.push_back(std::move(p));
    } else {
      fail(name, where() + "unexpected " + quote_token(line));
    }
  }
  fail(name, "header has no 'end_header' line");
}

/// Names the property being read, for error messages; built into text only on failure.
struct PlyWhere {
  const PlyElement& e;
  std::uint64_t k;
  const PlyProperty& p;
  std::string str() const {
    return e.name + " " + std::to_string(k) + " (of " + std::to_string(e.count) + ") property " +
           quote_token(p.name);
  }
};

/// Walks binary element records: bounds-checked reads from data[pos..].
struct PlyBinaryCursor {
  std::string_view data;
  std::size_t pos;
  bool swap;
  const std::filesystem::path& name;

  const char* take(std::size_t n, const PlyWhere& w) {
    if (n > data.size() - pos)
      fail(name, "truncated at byte offset " + std::to_string(pos) + ": " + w.str() + " needs " +
                     std::to_string(n) + " bytes, " + std::to_string(data.size() - pos) +
                     " left");
    const char* p = data.data() + pos;
    pos += n;
    return p;
  }
  void skip_list(const PlyWhere& w) {
    const double len = load_scalar(take(scalar_size(w.p.count_type), w), w.p.count_type, swap);
    if (len < 0) fail(name, w.str() + ": list length is negative");
    const std::size_t item = scalar_size(w.p.type);
    const std::size_t left = data.size() - pos;
    if (len > static_cast<double>(left / item))
      fail(name, "truncated at byte offset " + std::to_string(pos) + ": " + w.str() +
                     ": a list of " + std::to_string(static_cast<std::uint64_t>(len)) +
                     " items does not fit in the " + std::to_string(left) + " bytes left");
    pos += static_cast<std::size_t>(len) * item;
  }
  /// Reads one scalar property; stores it (scaled) when it fills a slot.
  void value(const PlyWhere& w, const Slot* slot, double& out) {
    const char* at = take(scalar_size(w.p.type), w);
    if (slot) out = load_scalar(at, w.p.type, swap) * slot->scale;
  }
};

/// Walks ascii element records, token by token.
struct PlyAsciiCursor {
  Tokens toks;
  const std::filesystem::path& name;

  std::string_view take(const PlyWhere& w) {
    std::string_view t;
    if (!toks.next(t))
      fail(name, "ascii data ends early, after line " + std::to_string(toks.line()) + ": " +
                     w.str() + " is missing");
    return t;
  }
  void skip_list(const PlyWhere& w) {
    const std::string_view t = take(w);
    std::uint64_t len = 0;
    if (!parse_int(t, len))
      fail(name, "line " + std::to_string(toks.line()) + ": " + w.str() + ": list length " +
                     quote_token(t) + " is not a non-negative integer");
    for (std::uint64_t k = 0; k < len; ++k) take(w);
  }
  void value(const PlyWhere& w, const Slot* slot, double& out) {
    const std::string_view t = take(w);
    if (slot && !parse_slot_value(t, *slot, out))
      fail(name, "line " + std::to_string(toks.line()) + ": " + w.str() + ": " + quote_token(t) +
                     " is not a number");
  }
};

/// Skips all instances of an element that comes before the vertex element.
template <class Cursor>
void ply_skip_element(Cursor& cur, const PlyElement& e) {
  if (e.props.empty()) return;  // such instances take no bytes
  for (std::uint64_t k = 0; k < e.count; ++k)
    for (const PlyProperty& p : e.props) {
      const PlyWhere w{e, k, p};
      double unused;
      if (p.list) cur.skip_list(w);
      else cur.value(w, nullptr, unused);
    }
}

/// Reads the vertex element's instances into points; role_of maps a property to its slot.
template <class Cursor, class P>
void ply_read_vertices(Cursor& cur, const PlyElement& vertex, const Layout& layout,
                       const std::vector<int>& role_of, std::vector<P>& out,
                       std::size_t& dropped) {
  double v[kRoles];
  for (std::uint64_t k = 0; k < vertex.count; ++k) {
    for (double& x : v) x = 0.0;
    for (std::size_t j = 0; j < vertex.props.size(); ++j) {
      const PlyWhere w{vertex, k, vertex.props[j]};
      double unused;
      const int r = role_of[j];
      if (w.p.list) cur.skip_list(w);
      else if (r >= 0) cur.value(w, &layout.slots[r], v[r]);
      else cur.value(w, nullptr, unused);
    }
    emit_point(out, layout, v, dropped);
  }
}

}  // namespace detail

/// Parses a PLY file held in memory; name stands for the path in error messages.
template <class P = PointXYZIT>
std::vector<P> parse_ply(std::string_view data, const std::string& name,
                         const ReadOptions& opt = {}, ReadStats* stats = nullptr) {
  using namespace detail;
  point::require_point<P>();
  const std::filesystem::path path(name);
  const PlyHeader h = parse_ply_header(data, path);
  std::size_t vi = 0;
  while (vi < h.elements.size() && h.elements[vi].name != "vertex") ++vi;
  if (vi == h.elements.size()) fail(path, "no 'vertex' element in the header");
  const PlyElement& vertex = h.elements[vi];

  Layout layout;
  for (std::size_t k = 0; k < vertex.props.size(); ++k)
    if (!vertex.props[k].list) layout.offer(vertex.props[k].name, vertex.props[k].type, k);
  if (const auto m = layout.missing_xyz(); !m.empty())
    fail(path, "the vertex element has no '" + std::string(m) + "' property");
  std::vector<int> role_of(vertex.props.size(), -1);
  for (int r = 0; r < kRoles; ++r)
    if (layout.slots[r].present) role_of[layout.slots[r].where] = r;

  if (vertex.count > opt.max_points)
    fail(path, "header claims " + std::to_string(vertex.count) +
                   " vertices, more than ReadOptions::max_points (" +
                   std::to_string(opt.max_points) + ")");
  const std::size_t count = static_cast<std::size_t>(vertex.count);
  const std::size_t left = data.size() - h.data_offset;
  const bool binary = h.format != PlyFormat::kAscii;
  // The fewest bytes a vertex can take: its fixed-size fields plus list lengths (binary), or one
  // character and one separator per value (ascii).
  std::size_t min_vertex = 0;
  for (const PlyProperty& p : vertex.props)
    min_vertex += binary ? scalar_size(p.list ? p.count_type : p.type) : 2;
  const std::size_t room = binary ? left : left + 1;
  if (count > 0 && count > room / min_vertex)
    fail(path, "header claims " + std::to_string(count) + " vertices of at least " +
                   std::to_string(min_vertex) + " bytes, but only " + std::to_string(left) +
                   " bytes follow the header (which ends at byte offset " +
                   std::to_string(h.data_offset) + ")");

  std::vector<P> out;
  out.reserve(count);
  std::size_t dropped = 0;
  if (binary) {
    const bool swap = (h.format == PlyFormat::kBinaryBigEndian) == host_is_little_endian();
    PlyBinaryCursor cur{data, h.data_offset, swap, path};
    for (std::size_t e = 0; e < vi; ++e) ply_skip_element(cur, h.elements[e]);
    if (vi > 0 && count > (data.size() - cur.pos) / min_vertex)
      fail(path, "truncated: " + std::to_string(count) + " vertices do not fit after byte offset " +
                     std::to_string(cur.pos));
    ply_read_vertices(cur, vertex, layout, role_of, out, dropped);
  } else {
    PlyAsciiCursor cur{Tokens(data.substr(h.data_offset), h.lines + 1), path};
    for (std::size_t e = 0; e < vi; ++e) ply_skip_element(cur, h.elements[e]);
    ply_read_vertices(cur, vertex, layout, role_of, out, dropped);
  }
  if (stats) *stats = ReadStats{count, dropped};
  return out;
}

template <class P = PointXYZIT>
std::vector<P> read_ply(const std::filesystem::path& path, const ReadOptions& opt = {},
                        ReadStats* stats = nullptr) {
  const auto bytes = detail::FileBytes::read(path);
  return parse_ply<P>(bytes.view(), path.string(), opt, stats);
}

namespace detail {
template <class P>
std::string ply_bytes(const std::vector<P>& points, bool binary) {
  std::string s = "ply\nformat ";
  s += binary ? "binary_little_endian" : "ascii";
  s += " 1.0\ncomment written by fastlo\nelement vertex ";
  append_int(s, points.size());
  s += "\nproperty float x\nproperty float y\nproperty float z\n";
  if (WrittenFields<P>::kIntensity) s += "property float intensity\n";
  if (WrittenFields<P>::kTime) s += "property double timestamp\n";
  s += "end_header\n";
  s.reserve(s.size() + points.size() * (binary ? 24 : 64));
  for (const P& p : points) {
    if (binary) append_binary_record(s, p);
    else append_ascii_record(s, p);
  }
  return s;
}
}  // namespace detail

/// Writes x y z (float), and intensity (float) and timestamp (double, seconds) when P has them;
/// binary little-endian by default, ascii with binary = false.
template <class P>
void write_ply(const std::filesystem::path& path, const std::vector<P>& points,
               bool binary = true) {
  point::require_point<P>();
  detail::write_file(path, detail::ply_bytes(points, binary));
}

}  // namespace fastlo::io
