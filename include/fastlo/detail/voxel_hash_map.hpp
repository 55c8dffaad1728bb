// SPDX-License-Identifier: MIT
#pragma once
/// A hash map from packed voxel keys (core/voxel_key.hpp) to a small value, for the maps'
/// persistent voxel tables: open addressing, linear probing, keys mixed by mix64, load at most
/// 1/2, deletion by backward shift (no tombstones, so probes stay short however much is pruned).
///
/// Why not tsl::robin_map: it offers no way to prefetch a key's slot. Inserting a keyframe
/// probes one map voxel per frame voxel, each a cache miss in a map of 10^5 voxels; a caller
/// that knows its next keys (SurfelMap::insert_moments) prefetches them and hides most of
/// the misses.
///
/// Key ~0 marks an empty slot: packed keys use 63 bits, so it is never a key. Pointers returned
/// by find / insert stay valid until the next insert (which may grow the table) or erase.
#include <fastlo/core/assert.hpp>
#include <fastlo/core/voxel_key.hpp>
#include <fastlo/detail/prefetch.hpp>

#include <cstdint>
#include <utility>
#include <vector>

namespace fastlo::detail {

template <class Value>
class VoxelHashMap {
 public:
  static constexpr std::uint64_t kEmpty = kNoVoxelKey;

  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  std::size_t capacity() const { return slots_.size(); }

  /// Remove every key, keeping the capacity: a table that is cleared and refilled (the loop
  /// verifier's maps, a reset odometry) does not grow and rehash from empty again.
  void clear() {
    for (Slot& s : slots_) s.key = kEmpty;
    size_ = 0;
  }

  /// Make room for n keys without growing.
  void reserve(std::size_t n) {
    std::size_t cap = 16;
    while (cap < 2 * n) cap <<= 1;
    if (cap > slots_.size()) rehash(cap);
  }

  /// The value stored for key, or nullptr.
  Value* find(std::uint64_t key) {
    return const_cast<Value*>(static_cast<const VoxelHashMap&>(*this).find(key));
  }
  const Value* find(std::uint64_t key) const { return find_hashed(key, mix64(key)); }

  /// find() and prefetch() for a caller that keeps h = mix64(key) with its key, so that a
  /// key prefetched and then looked up (several times) is hashed once.
  Value* find_hashed(std::uint64_t key, std::uint64_t h) {
    return const_cast<Value*>(static_cast<const VoxelHashMap&>(*this).find_hashed(key, h));
  }
  const Value* find_hashed(std::uint64_t key, std::uint64_t h) const {
    if (size_ == 0 || key == kEmpty) return nullptr;
    for (std::size_t i = static_cast<std::size_t>(h) & mask_;; i = (i + 1) & mask_) {
      const Slot& s = slots_[i];
      if (s.key == key) return &s.value;
      if (s.key == kEmpty) return nullptr;
    }
  }

  /// {value, inserted}: the value stored for key, default-constructed when key was absent.
  std::pair<Value*, bool> insert(std::uint64_t key) {
    FASTLO_ASSERT(key != kEmpty, "VoxelHashMap::insert: ~0 is not a voxel key");
    if (2 * (size_ + 1) > slots_.size()) rehash(slots_.empty() ? 16 : 2 * slots_.size());
    for (std::size_t i = home(key);; i = (i + 1) & mask_) {
      Slot& s = slots_[i];
      if (s.key == key) return {&s.value, false};
      if (s.key == kEmpty) {
        s.key = key;
        s.value = Value{};
        ++size_;
        return {&s.value, true};
      }
    }
  }

  /// Remove key; false when it was absent.
  bool erase(std::uint64_t key) {
    if (size_ == 0 || key == kEmpty) return false;
    std::size_t i = home(key);
    while (slots_[i].key != key) {
      if (slots_[i].key == kEmpty) return false;
      i = (i + 1) & mask_;
    }
    // Backward shift: move later members of the probe run into the hole when the hole lies
    // between their home slot and where they are (cyclically), so no probe passes an empty
    // slot before reaching its key.
    for (std::size_t j = (i + 1) & mask_; slots_[j].key != kEmpty; j = (j + 1) & mask_) {
      const std::size_t h = home(slots_[j].key);
      const bool hole_on_path = ((j - h) & mask_) >= ((j - i) & mask_);
      if (hole_on_path) {
        slots_[i] = slots_[j];
        i = j;
      }
    }
    slots_[i].key = kEmpty;
    --size_;
    return true;
  }

  /// Start loading key's home slot into the cache.
  void prefetch(std::uint64_t key) const { prefetch_hashed(mix64(key)); }
  void prefetch_hashed(std::uint64_t h) const {
    if (!slots_.empty()) detail::prefetch(slots_.data() + (static_cast<std::size_t>(h) & mask_));
  }

  /// f(key, value) for every entry, in slot order.
  template <class F>
  void for_each(F&& f) const {
    for (const Slot& s : slots_)
      if (s.key != kEmpty) f(s.key, s.value);
  }

 private:
  struct Slot {
    std::uint64_t key = kEmpty;
    Value value{};
  };

  std::size_t home(std::uint64_t key) const { return static_cast<std::size_t>(mix64(key)) & mask_; }

  void rehash(std::size_t cap) {
    std::vector<Slot> old(cap);
    old.swap(slots_);
    mask_ = cap - 1;
    for (const Slot& s : old) {
      if (s.key == kEmpty) continue;
      std::size_t i = home(s.key);
      while (slots_[i].key != kEmpty) i = (i + 1) & mask_;
      slots_[i] = s;
    }
  }

  std::vector<Slot> slots_;
  std::size_t mask_ = 0;
  std::size_t size_ = 0;
};

}  // namespace fastlo::detail
