// SPDX-License-Identifier: MIT
#pragma once
/// A per-frame voxel -> index table for downsampling: open addressing, linear probing, keys
/// mixed by mix64, and O(1) clearing by generation stamps so a table is reused across frames
/// without touching its memory. Insert-only (frames are rebuilt, never edited).
#include <fastlo/core/voxel_key.hpp>

#include <cstdint>
#include <vector>

namespace fastlo::detail {

class VoxelIndexTable {
 public:
  static constexpr std::uint32_t kNone = 0xffffffffu;

  /// Start a new frame able to hold at least n distinct keys without growing.
  void reset(std::size_t n) {
    std::size_t cap = 1024;
    while (cap < 2 * n) cap <<= 1;
    if (cap > keys_.size()) {
      keys_.assign(cap, 0);
      values_.assign(cap, 0);
      stamps_.assign(cap, 0);
      stamp_ = 0;
    }
    mask_ = keys_.size() - 1;
    if (++stamp_ == 0) {  // wrapped: clear once every 2^32 frames
      std::fill(stamps_.begin(), stamps_.end(), 0u);
      stamp_ = 1;
    }
    size_ = 0;
  }

  /// Index stored for key, inserting `value` when the key is new. Returns {index, inserted}.
  std::pair<std::uint32_t, bool> find_or_insert(std::uint64_t key, std::uint32_t value) {
    // Keep the load at most 1/2, whatever the caller's size hint was: a full table would make
    // the probe loop below endless.
    if (2 * (size_ + 1) > keys_.size()) grow();
    std::size_t i = static_cast<std::size_t>(mix64(key)) & mask_;
    while (true) {
      if (stamps_[i] != stamp_) {
        stamps_[i] = stamp_;
        keys_[i] = key;
        values_[i] = value;
        ++size_;
        return {value, true};
      }
      if (keys_[i] == key) return {values_[i], false};
      i = (i + 1) & mask_;
    }
  }

  std::size_t size() const { return size_; }

 private:
  void grow() {
    std::vector<std::uint64_t> keys(std::max<std::size_t>(1024, 2 * keys_.size()), 0);
    std::vector<std::uint32_t> values(keys.size(), 0), stamps(keys.size(), 0);
    const std::size_t mask = keys.size() - 1;
    for (std::size_t j = 0; j < keys_.size(); ++j) {
      if (stamps_[j] != stamp_) continue;
      std::size_t i = static_cast<std::size_t>(mix64(keys_[j])) & mask;
      while (stamps[i] == stamp_) i = (i + 1) & mask;
      stamps[i] = stamp_;
      keys[i] = keys_[j];
      values[i] = values_[j];
    }
    keys_.swap(keys);
    values_.swap(values);
    stamps_.swap(stamps);
    mask_ = mask;
  }

  std::vector<std::uint64_t> keys_;
  std::vector<std::uint32_t> values_;
  std::vector<std::uint32_t> stamps_;
  std::size_t mask_ = 0;
  std::size_t size_ = 0;
  std::uint32_t stamp_ = 0;
};

}  // namespace fastlo::detail
