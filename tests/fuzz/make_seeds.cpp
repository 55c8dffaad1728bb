// SPDX-License-Identifier: MIT
// Writes small valid seed inputs for the binary formats into <dir>/<target>/ (the text seeds are
// committed under tests/fuzz/corpus/). Run by the build: see CMakeLists.txt.
#include <fastlo/io/kitti.hpp>
#include <fastlo/io/pcd.hpp>
#include <fastlo/io/ply.hpp>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace fastlo;

namespace {

template <class T>
void put(std::string& s, T v, bool big = false) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big == io::detail::host_is_little_endian())
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
  s.append(b, sizeof(T));
}

std::vector<PointXYZIT> sample_points() {
  std::vector<PointXYZIT> pts;
  for (int i = 0; i < 6; ++i)
    pts.push_back({0.5f * i, -1.25f * i, 3.f - i, 10.f * i, 1635236489.0 + 0.01 * i});
  return pts;
}

/// binary_compressed PCD of x y z intensity ring(U2) t(U4 ns): a literal run, then one back
/// reference (the 4-point ring column repeats a 2-byte pattern).
std::string compressed_pcd() {
  std::string raw;
  const float xs[4] = {1, 2, 3, 4}, ys[4] = {-1, -2, -3, -4}, zs[4] = {0.5f, 0.25f, 0, -1},
              is[4] = {7, 8, 9, 10};
  for (const float* col : {xs, ys, zs, is})
    for (int i = 0; i < 4; ++i) put(raw, col[i]);
  for (int i = 0; i < 4; ++i) put<std::uint16_t>(raw, 5);
  for (int i = 0; i < 4; ++i) put<std::uint32_t>(raw, 1000u * static_cast<std::uint32_t>(i));
  // LZF: literal runs of up to 32 bytes, except bytes 64..71 (the ring column) which are the
  // first two bytes plus a reference of length 6 at distance 2.
  std::string lzf;
  auto literal = [&](std::size_t from, std::size_t to) {
    for (std::size_t p = from; p < to;) {
      const std::size_t n = std::min<std::size_t>(32, to - p);
      lzf += static_cast<char>(n - 1);
      lzf.append(raw, p, n);
      p += n;
    }
  };
  literal(0, 66);
  lzf += static_cast<char>((6 - 2) << 5);  // length 6, distance (0 << 8) + 1 + 1 = 2
  lzf += static_cast<char>(1);
  literal(72, raw.size());
  std::string s =
      "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity ring t\nSIZE 4 4 4 4 2 4\n"
      "TYPE F F F F U U\nCOUNT 1 1 1 1 1 1\nWIDTH 4\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
      "POINTS 4\nDATA binary_compressed\n";
  put<std::uint32_t>(s, static_cast<std::uint32_t>(lzf.size()));
  put<std::uint32_t>(s, static_cast<std::uint32_t>(raw.size()));
  return s + lzf;
}

/// Big-endian PLY with double coordinates, a list property and a face element after.
std::string big_endian_ply() {
  std::string s =
      "ply\nformat binary_big_endian 1.0\nelement vertex 2\nproperty double x\n"
      "property double y\nproperty double z\nproperty list uchar int junk\n"
      "property uint offset_time\nproperty uchar reflectivity\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  for (int i = 0; i < 2; ++i) {
    for (double v : {1.5 * i, -2.0, 0.125}) put(s, v, true);
    put<std::uint8_t>(s, 1, true);
    put<std::int32_t>(s, 42, true);
    put<std::uint32_t>(s, 5000u * static_cast<std::uint32_t>(i), true);
    put<std::uint8_t>(s, 200, true);
  }
  put<std::uint8_t>(s, 3, true);
  for (int k = 0; k < 3; ++k) put<std::int32_t>(s, k % 2, true);
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s <seed dir>\n", argv[0]);
    return 2;
  }
  const fs::path dir = argv[1];
  for (const char* t : {"kitti_bin", "ply", "pcd"}) fs::create_directories(dir / t);
  const auto pts = sample_points();
  try {
    io::write_kitti_bin(dir / "kitti_bin" / "six.bin", pts);
    std::vector<PointXYZI> odd = {{1, 2, 3, 4}, {std::numeric_limits<float>::quiet_NaN(), 0, 0, 0}};
    io::write_kitti_bin(dir / "kitti_bin" / "nan.bin", odd);
    io::write_ply(dir / "ply" / "binary.ply", pts, true);
    io::write_ply(dir / "ply" / "xyz.ply", std::vector<PointXYZ>{{1, 2, 3}}, true);
    io::detail::write_file(dir / "ply" / "big_endian.ply", big_endian_ply());
    io::write_pcd(dir / "pcd" / "binary.pcd", pts, true);
    io::write_pcd(dir / "pcd" / "xyz.pcd", std::vector<PointXYZ>{{1, 2, 3}}, true);
    io::detail::write_file(dir / "pcd" / "compressed.pcd", compressed_pcd());
    // Every seed must parse: a broken seed would only waste the fuzzer's time.
    io::read_kitti_bin(dir / "kitti_bin" / "six.bin");
    for (const auto& e : fs::directory_iterator(dir / "ply")) io::read_ply(e.path());
    for (const auto& e : fs::directory_iterator(dir / "pcd")) io::read_pcd(e.path());
  } catch (const io::IoError& e) {
    std::fprintf(stderr, "make_seeds: %s\n", e.what());
    return 1;
  }
  return 0;
}
