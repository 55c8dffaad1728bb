// SPDX-License-Identifier: MIT
#pragma once
/// detail::BrickIndex: a sparse 3-D grid of integer cells, each mapped to a 32-bit value (an
/// index into the caller's dense arrays), stored as hashed bricks of 4 x 4 x 4 cells.
///
/// A hash table of cells scatters neighbouring cells over the whole table: a lookup and its
/// neighbours' are separate cache misses, and a table sized for a map's reserve is mostly
/// empty lines. Here the hash table (detail::VoxelHashMap) holds one brick key per 64 cells and
/// a brick's 64 values are contiguous (x fastest, then y: one cache line holds a 4 x 4 slab of
/// one z), so neighbouring cells share a brick and its lines, and the table is 16-64 times
/// smaller. A brick whose last cell is erased is freed and its storage reused.
///
/// Coordinates must lie in the packed-key range (core/voxel_key.hpp). Values are the caller's;
/// kNone marks an absent cell and must not be stored.
#include <fastlo/core/voxel_key.hpp>
#include <fastlo/detail/reserve.hpp>
#include <fastlo/detail/voxel_hash_map.hpp>

#include <array>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

namespace fastlo::detail {

class BrickIndex {
  struct Brick;

 public:
  static constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

  /// Entries present.
  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }

  /// Room for about n entries (bricks: n / 16, a sparse surface's typical fill) without growing
  /// the hash table, the bricks' memory written once (detail/reserve.hpp): untouched, real6's
  /// first keyframe page-faulted 20 times on new bricks (~0.2 ms on this project's VM).
  void reserve(std::size_t n) {
    table_.reserve(n / 16 + 1);
    detail::reserve_touched(bricks_, n / 16 + 1, Brick{});
  }

  /// Remove every entry, keeping the capacity.
  void clear() {
    table_.clear();
    bricks_.clear();
    free_.clear();
    size_ = 0;
  }

  /// The value of cell (x, y, z), or kNone.
  std::uint32_t find(std::int32_t x, std::int32_t y, std::int32_t z) const {
    const std::uint32_t* b = table_.find(brick_key(x, y, z));
    return b ? bricks_[*b].value[slot(x, y, z)] : kNone;
  }

  /// The values of cell (x, y, z) and of its six face neighbours, in the order self, x - 1,
  /// x + 1, y - 1, y + 1, z - 1, z + 1 (kNone where absent or outside the key range). A
  /// neighbour in the cell's own brick (three of the six, on average) costs no hash lookup.
  void find_faces(std::int32_t x, std::int32_t y, std::int32_t z,
                  std::array<std::uint32_t, 7>& out) const {
    const std::uint32_t* bp = table_.find(brick_key(x, y, z));
    const Brick* own = bp ? &bricks_[*bp] : nullptr;
    out[0] = own ? own->value[slot(x, y, z)] : kNone;
    const std::int32_t c[3] = {x, y, z};
    for (int d = 0; d < 3; ++d) {
      for (int s = 0; s < 2; ++s) {
        std::int32_t n[3] = {x, y, z};
        n[d] += s ? 1 : -1;
        std::uint32_t& v = out[1 + 2 * d + s];
        // Within the brick unless the step crosses its face (c[d] & 3 at 0 going down, 3 up).
        if ((c[d] & 3) != (s ? 3 : 0)) {
          v = own ? own->value[slot(n[0], n[1], n[2])] : kNone;
        } else {
          v = n[d] < kKeyMin || n[d] > kKeyMax ? kNone : find(n[0], n[1], n[2]);
        }
      }
    }
  }

  /// The values of the 3 x 3 x 3 cells centred on (x, y, z), dz fastest, then dy, then dx (each
  /// what find() returns). The box spans at most two bricks an axis: each brick it touches is
  /// looked up once (one lookup for a cell inside its brick, at most eight), where a walk of the
  /// box in that order remembering the last brick crosses a brick face up to 18 times.
  void find_box(std::int32_t x, std::int32_t y, std::int32_t z,
                std::array<std::uint32_t, 27>& out) const {
    const std::int32_t b0[3] = {(x - 1) >> 2, (y - 1) >> 2, (z - 1) >> 2};
    const int two[3] = {((x + 1) >> 2) != b0[0], ((y + 1) >> 2) != b0[1], ((z + 1) >> 2) != b0[2]};
    const Brick* bricks[2][2][2] = {};
    for (int i = 0; i <= two[0]; ++i)
      for (int j = 0; j <= two[1]; ++j)
        for (int k = 0; k <= two[2]; ++k) {
          const std::uint32_t* b = table_.find(pack_key_unchecked(b0[0] + i, b0[1] + j, b0[2] + k));
          bricks[i][j][k] = b ? &bricks_[*b] : nullptr;
        }
    int n = 0;
    for (std::int32_t cx = x - 1; cx <= x + 1; ++cx)
      for (std::int32_t cy = y - 1; cy <= y + 1; ++cy)
        for (std::int32_t cz = z - 1; cz <= z + 1; ++cz, ++n) {
          const Brick* b = bricks[(cx >> 2) - b0[0]][(cy >> 2) - b0[1]][(cz >> 2) - b0[2]];
          out[n] = b ? b->value[slot(cx, cy, cz)] : kNone;
        }
  }

  /// {the value slot of cell (x, y, z), inserted}. When inserted the slot holds kNone and the
  /// caller must store a value in it before the next call. The reference stays valid until the
  /// next insert or erase.
  std::pair<std::uint32_t*, bool> insert(std::int32_t x, std::int32_t y, std::int32_t z) {
    const auto [bp, new_brick] = table_.insert(brick_key(x, y, z));
    if (new_brick) {
      if (!free_.empty()) {
        *bp = free_.back();
        free_.pop_back();
        bricks_[*bp] = Brick{};
      } else {
        *bp = static_cast<std::uint32_t>(bricks_.size());
        bricks_.emplace_back();
      }
    }
    Brick& brick = bricks_[*bp];
    std::uint32_t& v = brick.value[slot(x, y, z)];
    if (v != kNone) return {&v, false};
    ++brick.count;
    ++size_;
    return {&v, true};
  }

  /// Remove cell (x, y, z); returns its value, kNone when it was absent.
  std::uint32_t erase(std::int32_t x, std::int32_t y, std::int32_t z) {
    const std::uint64_t key = brick_key(x, y, z);
    const std::uint32_t* bp = table_.find(key);
    if (!bp) return kNone;
    const std::uint32_t b = *bp;
    Brick& brick = bricks_[b];
    std::uint32_t& v = brick.value[slot(x, y, z)];
    const std::uint32_t old = v;
    if (old == kNone) return kNone;
    v = kNone;
    --size_;
    if (--brick.count == 0) {
      table_.erase(key);
      free_.push_back(b);
    }
    return old;
  }

 private:
  struct Brick {
    std::array<std::uint32_t, 64> value;
    std::uint32_t count = 0;  // values present
    Brick() { value.fill(kNone); }
  };
  static_assert((-5 >> 2) == -2, "arithmetic right shift (floor division by 4) is assumed");
  static std::uint64_t brick_key(std::int32_t x, std::int32_t y, std::int32_t z) {
    return pack_key_unchecked(x >> 2, y >> 2, z >> 2);
  }
  static std::size_t slot(std::int32_t x, std::int32_t y, std::int32_t z) {
    return static_cast<std::size_t>((x & 3) | ((y & 3) << 2) | ((z & 3) << 4));
  }

  VoxelHashMap<std::uint32_t> table_;  // brick key -> index into bricks_
  std::vector<Brick> bricks_;
  std::vector<std::uint32_t> free_;  // indices of freed bricks
  std::size_t size_ = 0;
};

}  // namespace fastlo::detail
