// SPDX-License-Identifier: MIT
#pragma once
/// A per-frame voxel -> index table for downsampling: open addressing, linear probing, keys
/// mixed by mix64, and O(1) clearing by generation stamps so a table is reused across frames
/// without touching its memory. Insert-only (frames are rebuilt, never edited). A slot (key,
/// value, stamp) is 16 bytes, so a probe costs one cache line; prefetch() lets a caller that
/// knows its next keys start those misses early.
#include <fastlo/core/voxel_key.hpp>
#include <fastlo/detail/prefetch.hpp>

#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

namespace fastlo::detail {

class VoxelIndexTable {
 public:
  static constexpr std::uint32_t kNone = 0xffffffffu;

  /// Start a new frame able to hold at least n distinct keys without growing.
  void reset(std::size_t n) {
    const std::size_t cap = capacity_for(n);
    if (cap > slots_.size()) {
      slots_.assign(cap, Slot{});
      stamp_ = 0;
    }
    mask_ = slots_.size() - 1;
    if (++stamp_ == 0) {  // wrapped: clear once every 2^32 frames
      for (Slot& s : slots_) s.stamp = 0;
      stamp_ = 1;
    }
    size_ = 0;
  }

  /// Prefetch the slot where a probe for key starts: a caller that knows its next keys early
  /// hides the cache miss of find_or_insert.
  void prefetch(std::uint64_t key) const { prefetch_hashed(mix64(key)); }

  /// Index stored for key, inserting `value` when the key is new. Returns {index, inserted}.
  std::pair<std::uint32_t, bool> find_or_insert(std::uint64_t key, std::uint32_t value) {
    return find_or_insert_hashed(key, mix64(key), value);
  }

  /// prefetch() and find_or_insert() for a caller that keeps h = mix64(key) with its key, so
  /// that a key prefetched and then probed is hashed once.
  void prefetch_hashed(std::uint64_t h) const {
    detail::prefetch(slots_.data() + (static_cast<std::size_t>(h) & mask_));
  }
  std::pair<std::uint32_t, bool> find_or_insert_hashed(std::uint64_t key, std::uint64_t h,
                                                       std::uint32_t value) {
    // Keep the load at most 1/2, whatever the caller's size hint was: a full table would make
    // the probe loop below endless.
    if (2 * (size_ + 1) > slots_.size()) grow();
    std::size_t i = static_cast<std::size_t>(h) & mask_;
    while (true) {
      Slot& s = slots_[i];
      if (s.stamp != stamp_) {
        s.stamp = stamp_;
        s.key = key;
        s.value = value;
        ++size_;
        return {value, true};
      }
      if (s.key == key) return {s.value, false};
      i = (i + 1) & mask_;
    }
  }

  std::size_t size() const { return size_; }

  /// Allocate, and write, the slots for frames of up to n distinct keys now, so that a later
  /// reset(m), m <= n, neither allocates nor first-touches memory (detail/reserve.hpp). The
  /// current frame's keys are kept.
  void reserve(std::size_t n) {
    const std::size_t cap = capacity_for(n);
    if (cap > slots_.size()) rehash(cap);
  }

 private:
  // One 16-byte slot: a probe touches one cache line, not one per field.
  struct Slot {
    std::uint64_t key = 0;
    std::uint32_t value = 0;
    std::uint32_t stamp = 0;
  };

  // Slots for n keys at load <= 1/2: a power of two, at least 1024.
  static std::size_t capacity_for(std::size_t n) {
    std::size_t cap = 1024;
    while (cap < 2 * n) cap <<= 1;
    return cap;
  }

  void grow() { rehash(std::max<std::size_t>(1024, 2 * slots_.size())); }

  // Move the current frame's keys into cap (a power of two) fresh slots.
  void rehash(std::size_t cap) {
    std::vector<Slot> slots(cap);
    const std::size_t mask = slots.size() - 1;
    for (const Slot& old : slots_) {
      if (old.stamp != stamp_) continue;
      std::size_t i = static_cast<std::size_t>(mix64(old.key)) & mask;
      while (slots[i].stamp == stamp_) i = (i + 1) & mask;
      slots[i] = old;
    }
    slots_.swap(slots);
    mask_ = mask;
  }

  std::vector<Slot> slots_;
  std::size_t mask_ = 0;
  std::size_t size_ = 0;
  // A slot holds one of the current frame's keys when its stamp equals stamp_. Fresh slots
  // have stamp 0, so stamp_ is never 0 (reset() skips it when it wraps).
  std::uint32_t stamp_ = 1;
};

}  // namespace fastlo::detail
