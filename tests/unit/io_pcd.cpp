// SPDX-License-Identifier: MIT
#include <fastlo/io/pcd.hpp>

#include "io_helpers.hpp"
#include "test_data.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

using namespace fastlo;
using fastlo_test::require_io_error;
using fastlo_test::write_bytes;

namespace {

/// A point type with a ring, to check the optional set_ring hook.
struct RingPoint {
  float x = 0, y = 0, z = 0, intensity = 0;
  double time = 0;
  std::uint16_t ring = 0xffff;
};

}  // namespace

template <>
struct fastlo::PointTraits<RingPoint> : fastlo::detail::XyzMemberTraits<RingPoint> {
  static float intensity(const RingPoint& p) { return p.intensity; }
  static double time(const RingPoint& p) { return p.time; }
  static void set_intensity(RingPoint& p, float v) { p.intensity = v; }
  static void set_time(RingPoint& p, double t) { p.time = t; }
  static void set_ring(RingPoint& p, std::uint16_t r) { p.ring = r; }
};

namespace {

using io::detail::append_le;

/// A plain LZF compressor (greedy longest match in the 8 KiB window), independent of the
/// decoder under test: literal runs of up to 32 bytes, back references of 3..264 bytes.
std::string lzf_compress(const std::string& in) {
  std::string out;
  std::size_t lit_start = 0, i = 0;
  auto flush = [&](std::size_t end) {
    while (lit_start < end) {
      const std::size_t n = std::min<std::size_t>(32, end - lit_start);
      out += static_cast<char>(n - 1);
      out.append(in, lit_start, n);
      lit_start += n;
    }
  };
  while (i < in.size()) {
    std::size_t best_len = 0, best_dist = 0;
    for (std::size_t d = 1; d <= std::min<std::size_t>(i, 8192); ++d) {
      std::size_t l = 0;
      while (l < 264 && i + l < in.size() && in[i + l] == in[i + l - d]) ++l;
      if (l > best_len) best_len = l, best_dist = d;
    }
    if (best_len < 3) {
      ++i;
      continue;
    }
    flush(i);
    const std::size_t len = best_len - 2, off = best_dist - 1;
    if (len < 7) {
      out += static_cast<char>((len << 5) | (off >> 8));
    } else {
      out += static_cast<char>((7 << 5) | (off >> 8));
      out += static_cast<char>(len - 7);
    }
    out += static_cast<char>(off & 0xff);
    i += best_len;
    lit_start = i;
  }
  flush(in.size());
  return out;
}

std::string compressed_body(const std::string& raw) {
  const std::string c = lzf_compress(raw);
  std::string s;
  append_le<std::uint32_t>(s, static_cast<std::uint32_t>(c.size()));
  append_le<std::uint32_t>(s, static_cast<std::uint32_t>(raw.size()));
  return s + c;
}

std::string header(const std::string& fields, const std::string& size, const std::string& type,
                   const std::string& count, const std::string& wh, const std::string& data) {
  return "# .PCD v0.7\nVERSION 0.7\nFIELDS " + fields + "\nSIZE " + size + "\nTYPE " + type +
         "\nCOUNT " + count + "\n" + wh + "\nVIEWPOINT 0 0 0 1 0 0 0\nDATA " + data + "\n";
}
const std::string kXyzi[] = {"x y z intensity", "4 4 4 4", "F F F F", "1 1 1 1"};
std::string xyzi_header(std::size_t n, const std::string& data) {
  const std::string N = std::to_string(n);
  return header(kXyzi[0], kXyzi[1], kXyzi[2], kXyzi[3],
                "WIDTH " + N + "\nHEIGHT 1\nPOINTS " + N, data);
}

}  // namespace

TEST_CASE("PCD binary_compressed real scans (pjlab_static5)", "[io][pcd]") {
  FASTLO_REQUIRE_DATA(dir, "pcd/pjlab_static5");
  const std::pair<const char*, std::size_t> files[] = {
      {"2021-10-26-16-21-29-468.pcd", 80787}, {"2021-10-26-16-21-29-568.pcd", 80753},
      {"2021-10-26-16-21-29-668.pcd", 80793}, {"2021-10-26-16-21-29-768.pcd", 80764},
      {"2021-10-26-16-21-29-868.pcd", 80748}};
  for (const auto& [file, count] : files) {
    INFO(file);
    io::ReadStats st;
    const auto pts = io::read_pcd(dir / file, {}, &st);
    REQUIRE(pts.size() == count);
    CHECK(st.points_in_file == count);
    CHECK(st.dropped_nonfinite == 0);
    const auto [lo, hi] = std::minmax_element(
        pts.begin(), pts.end(), [](const auto& a, const auto& b) { return a.time < b.time; });
    CHECK(hi->time - lo->time >= 0.05);
    CHECK(hi->time - lo->time <= 0.15);
    CHECK(lo->time > 1.6e9);  // absolute seconds, as stored
  }
  // Decoded with a separate Python LZF decoder: x y z intensity ring timestamp, field-major.
  const auto pts = io::read_pcd<RingPoint>(dir / files[0].first);
  CHECK(pts.front().x == -5.9275656f);
  CHECK(pts.front().y == -6.421504f);
  CHECK(pts.front().z == -2.0133793f);
  CHECK(pts.front().intensity == 59.f);
  CHECK(pts.front().ring == 3);
  CHECK(pts.front().time == 1635236489.369082);
  CHECK(pts.back().x == -22.844563f);
  CHECK(pts.back().y == -23.498146f);
  CHECK(pts.back().z == -1.8380051f);
  CHECK(pts.back().intensity == 40.f);
  CHECK(pts.back().ring == 27);
  CHECK(pts.back().time == 1635236489.468977);
}

TEST_CASE("PCD Livox scans with WIDTH 0 HEIGHT 0 use POINTS", "[io][pcd]") {
  FASTLO_REQUIRE_DATA(dir, "livox/mid100_pair");
  const auto a = io::read_pcd<PointXYZI>(dir / "12.pcd");
  REQUIRE(a.size() == 246427);
  CHECK((a.front().x == 25.955f && a.front().y == -13.913f && a.front().z == 5.396f));
  CHECK((a.back().x == 6.617f && a.back().y == -2.286f && a.back().z == -0.428f));
  const auto b = io::read_pcd<PointXYZI>(dir / "13.pcd");
  REQUIRE(b.size() == 253311);
  CHECK((b.front().x == 22.214f && b.front().y == -19.455f && b.front().z == 5.481f));
  CHECK((b.back().x == 23.366f && b.back().y == -11.724f && b.back().z == 2.368f));
  CHECK(b.back().intensity == 0.f);
}

TEST_CASE("PCD: binary and ascii round trips are exact", "[io][pcd]") {
  const auto dir = fastlo_test::tmp_dir("io_pcd_rt");
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(-150.f, 150.f);
  std::vector<PointXYZIT> pts(5000);
  for (auto& p : pts) p = {u(rng), u(rng), u(rng), u(rng), 1e9 + u(rng)};
  pts[0] = {-0.0f, std::numeric_limits<float>::denorm_min(), std::numeric_limits<float>::max(),
            1.17549435e-38f, 5e-324};
  for (bool binary : {true, false}) {
    INFO((binary ? "binary" : "ascii"));
    const auto p = dir / (binary ? "b.pcd" : "a.pcd");
    io::write_pcd(p, pts, binary);
    const auto back = io::read_pcd(p);
    REQUIRE(back.size() == pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) {
      CHECK(std::memcmp(&back[i].x, &pts[i].x, 16) == 0);
      CHECK(std::memcmp(&back[i].time, &pts[i].time, 8) == 0);
    }
  }
  io::write_pcd(dir / "xyz.pcd", std::vector<PointXYZ>{{1.5f, 2.f, -3.f}}, false);
  CHECK(std::string(io::detail::FileBytes::read(dir / "xyz.pcd").view()) ==
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\n"
        "TYPE F F F\nCOUNT 1 1 1\nWIDTH 1\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 1\n"
        "DATA ascii\n1.5 2 -3\n");
}

TEST_CASE("LZF decoder inverts an independent compressor", "[io][pcd]") {
  std::mt19937 rng(11);
  for (int trial = 0; trial < 40; ++trial) {
    std::string raw;
    const int len = static_cast<int>(rng() % 3000);
    for (int i = 0; i < len; ++i) {
      const unsigned r = rng() % 10;
      if (r < 3) raw += static_cast<char>(rng());          // noise
      else if (r < 6) raw += 'a';                           // runs: overlapping references
      else if (!raw.empty()) raw += raw[rng() % raw.size()];
      else raw += 'x';
    }
    if (trial == 0) raw = std::string(2000, '\0');  // the longest references, distance 1
    const std::string c = lzf_compress(raw);
    std::string out(raw.size(), '?');
    io::detail::lzf_decompress(reinterpret_cast<const unsigned char*>(c.data()), c.size(),
                               out.data(), out.size(), "lzf", 0);
    CHECK(out == raw);
  }
}

TEST_CASE("PCD binary_compressed: field-major layout, counts, integer times", "[io][pcd]") {
  // Fields x y z, a 3-float normal, intensity as uint8, ring uint16, t uint32 nanoseconds.
  const std::size_t n = 300;
  std::vector<float> xs(n), ys(n), zs(n);
  std::string raw;
  for (std::size_t i = 0; i < n; ++i) xs[i] = 0.5f * float(i), ys[i] = -1.f, zs[i] = float(i % 7);
  for (float v : xs) append_le(raw, v);
  for (float v : ys) append_le(raw, v);
  for (float v : zs) append_le(raw, v);
  for (std::size_t i = 0; i < 3 * n; ++i) append_le(raw, 9.f);
  for (std::size_t i = 0; i < n; ++i) append_le<std::uint8_t>(raw, static_cast<std::uint8_t>(i));
  for (std::size_t i = 0; i < n; ++i) append_le<std::uint16_t>(raw, static_cast<std::uint16_t>(i % 64));
  for (std::size_t i = 0; i < n; ++i) append_le<std::uint32_t>(raw, static_cast<std::uint32_t>(i * 1000));
  const std::string file =
      header("x y z normal intensity ring t", "4 4 4 4 1 2 4", "F F F F U U U", "1 1 1 3 1 1 1",
             "WIDTH 30\nHEIGHT 10", "binary_compressed") +
      compressed_body(raw);
  const auto pts = io::parse_pcd<RingPoint>(file, "c.pcd");
  REQUIRE(pts.size() == n);
  for (std::size_t i = 0; i < n; ++i) {
    INFO(i);
    CHECK(pts[i].x == xs[i]);
    CHECK(pts[i].y == -1.f);
    CHECK(pts[i].z == zs[i]);
    CHECK(pts[i].intensity == float(i % 256));
    CHECK(pts[i].ring == i % 64);
    CHECK(pts[i].time == double(i * 1000) * 1e-9);
  }
}

TEST_CASE("PCD ascii and binary: padding fields, COUNT > 1, NaN points", "[io][pcd]") {
  io::ReadStats st;
  const auto a = io::parse_pcd(
      header("_ x y z rgb offset_time", "1 4 4 4 4 4", "U F F F F U", "2 1 1 1 1 1",
             "WIDTH 0\nHEIGHT 0\nPOINTS 4", "ascii") +
          "0 0 1 2 3 4.2e6 100\n"
          "\n"
          "0 0 nan 2 3 0 200\r\n"
          "0 0 -1.5 2 inf 0 300\n"
          "0 0 7 8 9 0 4000000000\n",
      "a.pcd", {}, &st);
  REQUIRE(a.size() == 2);
  CHECK(st.points_in_file == 4);
  CHECK(st.dropped_nonfinite == 2);
  CHECK(a[0].x == 1.f);
  CHECK(a[0].intensity == 0.f);  // no intensity field ("rgb" is not one)
  CHECK(a[0].time == 100 * 1e-9);  // integer offset_time: nanoseconds
  CHECK(a[1].time == 4000000000 * 1e-9);

  std::string b = header("x y z intensity", "8 8 8 2", "F F F I", "1 1 1 1",
                         "WIDTH 2\nHEIGHT 1", "binary");
  for (double v : {1.25, -2.5, 3.0}) append_le(b, v);
  append_le<std::int16_t>(b, -7);
  for (double v : {0.0, std::numeric_limits<double>::infinity(), 3.0}) append_le(b, v);
  append_le<std::int16_t>(b, 1);
  const auto bp = io::parse_pcd(b, "b.pcd", {}, &st);
  REQUIRE(bp.size() == 1);
  CHECK(st.dropped_nonfinite == 1);
  CHECK(bp[0].y == -2.5f);
  CHECK(bp[0].intensity == -7.f);
}

TEST_CASE("PCD: bad files throw IoError naming the file and the problem", "[io][pcd]") {
  const auto dir = fastlo_test::tmp_dir("io_pcd_bad");
  std::string body;
  for (int i = 0; i < 4 * 9; ++i) append_le(body, 1.f);  // 9 points of the 10 promised
  const auto trunc = write_bytes(dir / "trunc.pcd", xyzi_header(10, "binary") + body);
  require_io_error([&] { io::read_pcd(trunc); }, trunc,
                   {"truncated", "10 points of 16 bytes", "only 144 follow", "byte offset"});

  const auto trunc_asc =
      write_bytes(dir / "trunc_ascii.pcd", xyzi_header(3, "ascii") + "1.0 2.0 3.0 4.0\n5 6 7 8\n");
  require_io_error([&] { io::read_pcd(trunc_asc); }, trunc_asc,
                   {"truncated", "claims 3 points", "holds 2"});
  require_io_error([&] { io::parse_pcd(xyzi_header(2, "ascii") + "1.0 2 3 4\n5 6 7\n", "cnt"); },
                   "cnt", {"line 13", "expected 4 values, found 3"});
  // Fewer bytes than one character and a separator per value: caught before parsing.
  require_io_error([&] { io::parse_pcd(xyzi_header(3, "ascii") + "1 2 3 4\n5 6 7 8\n", "few"); },
                   "few", {"claims 3 points of 4 values", "only 16 bytes follow"});
  require_io_error([&] { io::parse_pcd(xyzi_header(1, "ascii") + "1 2 three 4\n", "tok"); },
                   "tok", {"line 12", "field 'z'", "'three' is not a number"});

  // binary_compressed: valid framing around broken LZF streams.
  auto compressed = [&](std::uint32_t usize, const std::string& lzf, std::size_t n) {
    std::string s = xyzi_header(n, "binary_compressed");
    append_le<std::uint32_t>(s, static_cast<std::uint32_t>(lzf.size()));
    append_le<std::uint32_t>(s, usize);
    return s + lzf;
  };
  const std::string backref_first("\x20\x00", 2);  // length 3, distance 1, at output offset 0
  const auto bad_ref = write_bytes(dir / "bad_ref.pcd", compressed(16, backref_first, 1));
  require_io_error([&] { io::read_pcd(bad_ref); }, bad_ref,
                   {"corrupt LZF data at byte offset", "before the start"});
  const auto cut = write_bytes(dir / "cut.pcd", compressed(16, std::string("\x0f" "abc", 4), 1));
  require_io_error([&] { io::read_pcd(cut); }, cut, {"corrupt LZF data", "literal run of 16 bytes"});
  const auto shortlzf = write_bytes(dir / "short.pcd", compressed(16, std::string("\x03" "abcd", 5), 1));
  require_io_error([&] { io::read_pcd(shortlzf); }, shortlzf,
                   {"decompresses to 4 bytes", "header says 16"});
  const auto liar = write_bytes(dir / "liar.pcd", compressed(1600000, std::string("\x03" "abcd", 5), 100000));
  require_io_error([&] { io::read_pcd(liar); }, liar,
                   {"uncompressed size 1600000 cannot come from 5 bytes"});
  const auto mismatch = write_bytes(dir / "mismatch.pcd", compressed(12, std::string("\x0b" "abcdefghijkl", 13), 1));
  require_io_error([&] { io::read_pcd(mismatch); }, mismatch,
                   {"uncompressed size 12", "is not 1 points x 16 bytes"});
  std::string over = xyzi_header(1, "binary_compressed");
  append_le<std::uint32_t>(over, 1000);
  append_le<std::uint32_t>(over, 16);
  require_io_error([&] { io::parse_pcd(over + "abc", "over"); }, "over",
                   {"1000 bytes of compressed data", "only 3 follow"});
  require_io_error([&] { io::parse_pcd(xyzi_header(1, "binary_compressed") + "abc", "hdr"); },
                   "hdr", {"8-byte size header"});

  // Header problems.
  auto hdr = [&](const std::string& h, const std::string& name) { return io::parse_pcd(h, name); };
  require_io_error([&] { hdr(header(kXyzi[0], kXyzi[1], kXyzi[2], kXyzi[3], "WIDTH 5\nHEIGHT 2\nPOINTS 9", "ascii"), "wh"); },
                   "wh", {"WIDTH * HEIGHT = 10 but POINTS = 9"});
  require_io_error([&] { hdr(header(kXyzi[0], "4 4 4 2", "F F F F", kXyzi[3], "POINTS 0", "ascii"), "f2"); },
                   "f2", {"field 'intensity'", "unsupported TYPE 'F' with SIZE '2'"});
  require_io_error([&] { hdr(header(kXyzi[0], kXyzi[1], "F F F Q", kXyzi[3], "POINTS 0", "ascii"), "q"); },
                   "q", {"field 'intensity'", "TYPE 'Q'"});
  require_io_error([&] { hdr(header("a y z", "4 4 4", "F F F", "1 1 1", "POINTS 0", "ascii"), "nox"); },
                   "nox", {"no 'x' field"});
  require_io_error([&] { hdr(header(kXyzi[0], "4 4 4", kXyzi[2], kXyzi[3], "POINTS 0", "ascii"), "sz"); },
                   "sz", {"4 FIELDS but 3 SIZE"});
  require_io_error([&] { hdr(header(kXyzi[0], kXyzi[1], kXyzi[2], kXyzi[3], "POINTS 0", "zip"), "dz"); },
                   "dz", {"unknown DATA type 'zip'"});
  require_io_error([&] { hdr("VERSION 0.7\nFIELDS x y z\n", "nodata"); }, "nodata",
                   {"no DATA line"});
  require_io_error([&] { hdr("VERSION 0.7\nCOLOR red\n", "kw"); }, "kw",
                   {"header line 2", "unknown keyword 'COLOR'"});
  require_io_error([&] { hdr(header(kXyzi[0], kXyzi[1], kXyzi[2], kXyzi[3], "WIDTH -1\nHEIGHT 1", "ascii"), "neg"); },
                   "neg", {"WIDTH needs one non-negative integer"});
  io::ReadOptions small;
  small.max_points = 5;
  require_io_error([&] { io::parse_pcd(xyzi_header(6, "binary"), "max", small); }, "max",
                   {"6 points", "max_points (5)"});
  require_io_error([&] { io::read_pcd(dir / "missing.pcd"); }, dir / "missing.pcd",
                   {"no such file"});
}
