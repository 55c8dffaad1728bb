// SPDX-License-Identifier: MIT
#pragma once
/// PCD v0.7 point clouds: DATA ascii, binary and binary_compressed.
///
/// FIELDS / SIZE / TYPE / COUNT describe each point; types F (4, 8 bytes), I and U (1, 2, 4, 8).
/// x, y, z are required; intensity, time and ring come from the field names in io/fields.hpp
/// (integer time fields are nanoseconds, float ones seconds). A field with COUNT > 1 gives its
/// first element. The point count is WIDTH * HEIGHT; when that is 0 (some Livox tools write
/// WIDTH 0 HEIGHT 0) POINTS is used, and when both are set they must agree.
///
/// binary_compressed data is a uint32 compressed size, a uint32 uncompressed size and an LZF
/// stream (liblzf's format) that decompresses to the fields stored one after another, each for
/// all points (field-major). The sizes are checked against the header and the file before
/// anything is allocated; truncated or corrupt data throws IoError naming the byte offset.
#include <fastlo/io/error.hpp>
#include <fastlo/io/fields.hpp>
#include <fastlo/io/file.hpp>
#include <fastlo/io/options.hpp>
#include <fastlo/io/text.hpp>
#include <fastlo/point/types.hpp>

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace fastlo::io {

namespace detail {

enum class PcdData { kAscii, kBinary, kBinaryCompressed };

struct PcdField {
  std::string name;
  Scalar type = Scalar::kF32;
  std::size_t size = 4;    // bytes of one element
  std::size_t count = 1;   // elements
  std::size_t offset = 0;  // byte offset in a row-major record
  std::size_t value = 0;   // index of its first value in an ascii line
};

struct PcdHeader {
  std::vector<PcdField> fields;
  std::size_t point_step = 0;  // bytes per point
  std::size_t values = 0;      // values per point (sum of COUNTs)
  std::size_t points = 0;
  PcdData data = PcdData::kAscii;
  std::size_t data_offset = 0;
  std::size_t lines = 0;
};

inline bool pcd_scalar(char type, std::size_t size, Scalar& out) {
  switch (type) {
    case 'F':
      if (size == 4) out = Scalar::kF32;
      else if (size == 8) out = Scalar::kF64;
      else return false;
      return true;
    case 'I':
    case 'U': {
      const bool u = type == 'U';
      if (size == 1) out = u ? Scalar::kU8 : Scalar::kI8;
      else if (size == 2) out = u ? Scalar::kU16 : Scalar::kI16;
      else if (size == 4) out = u ? Scalar::kU32 : Scalar::kI32;
      else if (size == 8) out = u ? Scalar::kU64 : Scalar::kI64;
      else return false;
      return true;
    }
    default: return false;
  }
}

inline PcdHeader parse_pcd_header(std::string_view data, const std::filesystem::path& name) {
  constexpr std::size_t kMaxCount = std::size_t(1) << 20;  // elements in one field
  constexpr std::size_t kMaxStep = std::size_t(1) << 24;   // bytes per point
  PcdHeader h;
  Lines lines(data);
  std::string_view line;
  std::vector<std::string_view> names, sizes, types, counts;
  std::uint64_t width = 0, height = 0, points = 0;
  bool have_width = false, have_height = false, have_points = false, have_data = false;
  auto where = [&] { return "header line " + std::to_string(lines.number()) + ": "; };
  while (!have_data && lines.next(line)) {
    if (is_blank_or_comment(line)) continue;
    Tokens toks(line);
    std::string_view key, t;
    toks.next(key);
    std::vector<std::string_view> rest;
    while (toks.next(t)) rest.push_back(t);
    auto one_uint = [&](std::uint64_t& v, bool& have) {
      if (rest.size() != 1 || !parse_int(rest[0], v))
        fail(name, where() + std::string(key) + " needs one non-negative integer");
      have = true;
    };
    if (key == "VERSION" || key == "VIEWPOINT") continue;
    if (key == "FIELDS") names = rest;
    else if (key == "SIZE") sizes = rest;
    else if (key == "TYPE") types = rest;
    else if (key == "COUNT") counts = rest;
    else if (key == "WIDTH") one_uint(width, have_width);
    else if (key == "HEIGHT") one_uint(height, have_height);
    else if (key == "POINTS") one_uint(points, have_points);
    else if (key == "DATA") {
      if (rest.size() != 1) fail(name, where() + "DATA needs one of ascii, binary, binary_compressed");
      if (rest[0] == "ascii") h.data = PcdData::kAscii;
      else if (rest[0] == "binary") h.data = PcdData::kBinary;
      else if (rest[0] == "binary_compressed") h.data = PcdData::kBinaryCompressed;
      else fail(name, where() + "unknown DATA type " + quote_token(rest[0]));
      have_data = true;
    } else {
      fail(name, where() + "unknown keyword " + quote_token(key));
    }
  }
  if (!have_data) fail(name, "not a PCD file, or its header has no DATA line");
  h.data_offset = lines.offset();
  h.lines = lines.number();
  if (names.empty()) fail(name, "header has no FIELDS");
  if (sizes.size() != names.size() || types.size() != names.size() ||
      (!counts.empty() && counts.size() != names.size()))
    fail(name, "header lists " + std::to_string(names.size()) + " FIELDS but " +
                   std::to_string(sizes.size()) + " SIZE, " + std::to_string(types.size()) +
                   " TYPE and " + std::to_string(counts.size()) + " COUNT entries");
  for (std::size_t f = 0; f < names.size(); ++f) {
    PcdField fd;
    fd.name = std::string(names[f]);
    if (!parse_int(sizes[f], fd.size) || types[f].size() != 1 ||
        !pcd_scalar(types[f][0], fd.size, fd.type))
      fail(name, "field " + quote_token(names[f]) + ": unsupported TYPE " + quote_token(types[f]) +
                     " with SIZE " + quote_token(sizes[f]));
    if (!counts.empty() && (!parse_int(counts[f], fd.count) || fd.count == 0 ||
                            fd.count > kMaxCount))
      fail(name, "field " + quote_token(names[f]) + ": bad COUNT " + quote_token(counts[f]));
    fd.offset = h.point_step;
    fd.value = h.values;
    h.point_step += fd.size * fd.count;
    h.values += fd.count;
    if (h.point_step > kMaxStep)
      fail(name, "field " + quote_token(names[f]) + ": points larger than " +
                     std::to_string(kMaxStep) + " bytes are not supported");
    h.fields.push_back(std::move(fd));
  }
  if (height != 0 && width > UINT64_MAX / height) fail(name, "WIDTH * HEIGHT overflows");
  const std::uint64_t wh = width * height;
  std::uint64_t n = wh;
  if (have_points) {
    if (wh == 0) n = points;
    else if (points != wh)
      fail(name, "WIDTH * HEIGHT = " + std::to_string(wh) + " but POINTS = " +
                     std::to_string(points));
  } else if (!have_width || !have_height) {
    fail(name, "header has neither POINTS nor WIDTH and HEIGHT");
  }
  if (n > SIZE_MAX) fail(name, "point count does not fit in memory");
  h.points = static_cast<std::size_t>(n);
  return h;
}

/// liblzf decompression (lzf_d.c) of in into exactly out_len bytes at out. base is in's byte
/// offset in the file, for error messages.
inline void lzf_decompress(const unsigned char* in, std::size_t in_len, char* out,
                           std::size_t out_len, const std::filesystem::path& name,
                           std::size_t base) {
  std::size_t ip = 0, op = 0;
  auto bad = [&](const std::string& what) {
    fail(name, "corrupt LZF data at byte offset " + std::to_string(base + ip) + ": " + what);
  };
  while (ip < in_len) {
    const unsigned ctrl = in[ip++];
    if (ctrl < 32) {  // literal run of ctrl + 1 bytes
      const std::size_t len = ctrl + 1;
      if (len > in_len - ip) bad("literal run of " + std::to_string(len) + " bytes is cut off");
      if (len > out_len - op) bad("output exceeds the uncompressed size " + std::to_string(out_len));
      std::memcpy(out + op, in + ip, len);
      ip += len;
      op += len;
    } else {  // back reference: length (ctrl >> 5) + 2, distance from 13 bits + 1
      std::size_t len = ctrl >> 5;
      if (ip >= in_len) bad("back reference is cut off");
      if (len == 7) {
        len += in[ip++];
        if (ip >= in_len) bad("back reference is cut off");
      }
      const std::size_t dist = ((std::size_t(ctrl) & 0x1f) << 8) + in[ip++] + 1;
      if (dist > op) bad("back reference points before the start of the data");
      len += 2;
      if (len > out_len - op) bad("output exceeds the uncompressed size " + std::to_string(out_len));
      if (dist >= len) {  // source and destination do not overlap
        std::memcpy(out + op, out + op - dist, len);
        op += len;
      } else {  // overlapping: a repeating pattern, byte by byte
        for (std::size_t k = 0; k < len; ++k, ++op) out[op] = out[op - dist];
      }
    }
  }
  if (op != out_len)
    fail(name, "LZF data decompresses to " + std::to_string(op) + " bytes, the header says " +
                   std::to_string(out_len));
}

}  // namespace detail

/// Parses a PCD file held in memory; name stands for the path in error messages.
template <class P = PointXYZIT>
std::vector<P> parse_pcd(std::string_view data, const std::string& name,
                         const ReadOptions& opt = {}, ReadStats* stats = nullptr) {
  using namespace detail;
  point::require_point<P>();
  const std::filesystem::path path(name);
  const PcdHeader h = parse_pcd_header(data, path);
  Layout layout;
  for (std::size_t f = 0; f < h.fields.size(); ++f)
    layout.offer(h.fields[f].name, h.fields[f].type, f);
  if (const auto m = layout.missing_xyz(); !m.empty())
    fail(path, "no '" + std::string(m) + "' field");
  const std::size_t n = h.points;
  if (n > opt.max_points)
    fail(path, "header claims " + std::to_string(n) + " points, more than "
                   "ReadOptions::max_points (" + std::to_string(opt.max_points) + ")");
  const std::size_t left = data.size() - h.data_offset;
  const char* body = data.data() + h.data_offset;
  const std::string at_offset = " after the header (which ends at byte offset " +
                                std::to_string(h.data_offset) + ")";

  std::vector<P> out;
  std::size_t dropped = 0;
  double v[kRoles] = {};
  int roles[kRoles];
  int nroles = 0;
  for (int r = 0; r < kRoles; ++r)
    if (layout.slots[r].present) roles[nroles++] = r;
  auto field = [&](int r) -> const PcdField& { return h.fields[layout.slots[r].where]; };

  if (h.data == PcdData::kAscii) {
    // Each point needs at least one character and one separator per value.
    if (n > 0 && n > (left + 1) / (2 * h.values))
      fail(path, "header claims " + std::to_string(n) + " points of " + std::to_string(h.values) +
                     " values, but only " + std::to_string(left) + " bytes follow" + at_offset);
    out.reserve(n);
    auto role_of_value = [&](std::size_t j) {
      for (int k = 0; k < nroles; ++k)
        if (field(roles[k]).value == j) return roles[k];
      return -1;
    };
    Lines lines(data.substr(h.data_offset));
    std::string_view line;
    std::size_t read = 0;
    while (read < n && lines.next(line)) {
      if (trim(line).empty()) continue;
      const std::size_t line_no = h.lines + lines.number();
      Tokens toks(line);
      std::string_view t;
      std::size_t j = 0;
      for (; toks.next(t); ++j) {
        if (j >= h.values) continue;
        const int r = role_of_value(j);
        if (r >= 0 && !parse_slot_value(t, layout.slots[r], v[r]))
          fail(path, "line " + std::to_string(line_no) + ": field " + quote_token(field(r).name) +
                         ": " + quote_token(t) + " is not a number");
      }
      if (j != h.values)
        fail(path, "line " + std::to_string(line_no) + ": expected " + std::to_string(h.values) +
                       " values, found " + std::to_string(j));
      emit_point(out, layout, v, dropped);
      ++read;
    }
    if (read < n)
      fail(path, "truncated: the header claims " + std::to_string(n) + " points, the ascii data "
                     "holds " + std::to_string(read));
  } else if (h.data == PcdData::kBinary) {
    if (n > 0 && n > left / h.point_step)
      fail(path, "truncated: " + std::to_string(n) + " points of " + std::to_string(h.point_step) +
                     " bytes need " + std::to_string(n) + " x " + std::to_string(h.point_step) +
                     " bytes, only " + std::to_string(left) + " follow" + at_offset);
    out.reserve(n);
    const bool swap = !host_is_little_endian();
    for (std::size_t i = 0; i < n; ++i) {
      const char* rec = body + i * h.point_step;
      for (int k = 0; k < nroles; ++k) {
        const int r = roles[k];
        v[r] = load_scalar(rec + field(r).offset, field(r).type, swap) * layout.slots[r].scale;
      }
      emit_point(out, layout, v, dropped);
    }
  } else {
    if (left < 8)
      fail(path, "truncated: binary_compressed data needs an 8-byte size header, only " +
                     std::to_string(left) + " bytes follow" + at_offset);
    const std::uint32_t csize = load_bytes<std::uint32_t>(body, !host_is_little_endian());
    const std::uint32_t usize = load_bytes<std::uint32_t>(body + 4, !host_is_little_endian());
    if (csize > left - 8)
      fail(path, "truncated: " + std::to_string(csize) + " bytes of compressed data announced at "
                     "byte offset " + std::to_string(h.data_offset) + ", only " +
                     std::to_string(left - 8) + " follow");
    if (n > 0 && (n > std::size_t(UINT32_MAX) / h.point_step || usize != n * h.point_step))
      fail(path, "uncompressed size " + std::to_string(usize) + " at byte offset " +
                     std::to_string(h.data_offset + 4) + " is not " + std::to_string(n) +
                     " points x " + std::to_string(h.point_step) + " bytes");
    if (n == 0 && usize != 0)
      fail(path, "uncompressed size " + std::to_string(usize) + " for 0 points");
    // An LZF token of 3 bytes expands to at most 264: a larger claim is a lie.
    if (usize / 88 > csize)
      fail(path, "uncompressed size " + std::to_string(usize) + " cannot come from " +
                     std::to_string(csize) + " bytes of LZF data");
    std::unique_ptr<char[]> raw(new char[usize > 0 ? usize : 1]);
    lzf_decompress(reinterpret_cast<const unsigned char*>(body + 8), csize, raw.get(), usize,
                   path, h.data_offset + 8);
    out.reserve(n);
    // Field-major: field f starts at n * (bytes of the fields before it).
    const char* col[kRoles] = {};
    std::size_t elem[kRoles] = {};
    for (int k = 0; k < nroles; ++k) {
      const PcdField& f = field(roles[k]);
      col[roles[k]] = raw.get() + n * f.offset;
      elem[roles[k]] = f.size * f.count;
    }
    const bool swap = !host_is_little_endian();
    for (std::size_t i = 0; i < n; ++i) {
      for (int k = 0; k < nroles; ++k) {
        const int r = roles[k];
        v[r] = load_scalar(col[r] + i * elem[r], field(r).type, swap) * layout.slots[r].scale;
      }
      emit_point(out, layout, v, dropped);
    }
  }
  if (stats) *stats = ReadStats{n, dropped};
  return out;
}

template <class P = PointXYZIT>
std::vector<P> read_pcd(const std::filesystem::path& path, const ReadOptions& opt = {},
                        ReadStats* stats = nullptr) {
  const auto bytes = detail::FileBytes::read(path);
  return parse_pcd<P>(bytes.view(), path.string(), opt, stats);
}

namespace detail {
template <class P>
std::string pcd_bytes(const std::vector<P>& points, bool binary) {
  constexpr bool kI = WrittenFields<P>::kIntensity, kT = WrittenFields<P>::kTime;
  std::string s = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z";
  s += kI ? " intensity" : "";
  s += kT ? " timestamp" : "";
  s += "\nSIZE 4 4 4";
  s += kI ? " 4" : "";
  s += kT ? " 8" : "";
  s += "\nTYPE F F F";
  s += kI ? " F" : "";
  s += kT ? " F" : "";
  s += "\nCOUNT 1 1 1";
  s += kI ? " 1" : "";
  s += kT ? " 1" : "";
  s += "\nWIDTH ";
  append_int(s, points.size());
  s += "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS ";
  append_int(s, points.size());
  s += binary ? "\nDATA binary\n" : "\nDATA ascii\n";
  s.reserve(s.size() + points.size() * (binary ? 24 : 64));
  for (const P& p : points) {
    if (binary) append_binary_record(s, p);
    else append_ascii_record(s, p);
  }
  return s;
}
}  // namespace detail

/// Writes x y z (float), and intensity (float) and timestamp (double, seconds) when P has them;
/// DATA binary by default, ascii with binary = false.
template <class P>
void write_pcd(const std::filesystem::path& path, const std::vector<P>& points,
               bool binary = true) {
  point::require_point<P>();
  detail::write_file(path, detail::pcd_bytes(points, binary));
}

}  // namespace fastlo::io
