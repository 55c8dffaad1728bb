// SPDX-License-Identifier: MIT
// detail::VoxelHashMap (the SurfelMap's level-0 table) against std::unordered_map: random
// inserts, finds and erases, including erases inside probe runs that wrap around the end of a
// small table, where a wrong backward shift loses keys.
#include <fastlo/core/voxel_key.hpp>
#include <fastlo/detail/voxel_hash_map.hpp>

#include <catch2/catch.hpp>

#include <cstdint>
#include <random>
#include <unordered_map>
#include <vector>

namespace {

struct Val {
  std::uint32_t a = 7;  // default visible: insert must value-initialise new entries
  float b = 0.0f;
};

using Map = fastlo::detail::VoxelHashMap<Val>;

void check_same(const Map& m, const std::unordered_map<std::uint64_t, Val>& ref) {
  REQUIRE(m.size() == ref.size());
  for (const auto& [k, v] : ref) {
    const Val* got = m.find(k);
    REQUIRE(got != nullptr);
    CHECK(got->a == v.a);
  }
  std::size_t seen = 0;
  m.for_each([&](std::uint64_t k, const Val& v) {
    ++seen;
    const auto it = ref.find(k);
    REQUIRE(it != ref.end());
    CHECK(v.a == it->second.a);
  });
  CHECK(seen == ref.size());
}

}  // namespace

TEST_CASE("VoxelHashMap: insert, find, erase agree with std::unordered_map", "[detail]") {
  std::mt19937_64 rng(12345);
  for (int keyspace : {24, 300, 5000}) {  // small keyspaces: long probe runs and wrap-around
    INFO("keyspace " << keyspace);
    Map m;
    std::unordered_map<std::uint64_t, Val> ref;
    std::uniform_int_distribution<int> pick(0, keyspace - 1);
    std::uniform_int_distribution<int> op(0, 9);
    for (int step = 0; step < 40000; ++step) {
      const int c = pick(rng);
      const std::uint64_t key = fastlo::pack_key_unchecked(c % 7 - 3, c / 7 - 20, c % 3);
      const int o = op(rng);
      if (o < 5) {
        const auto [v, inserted] = m.insert(key);
        const bool ref_inserted = ref.find(key) == ref.end();
        REQUIRE(inserted == ref_inserted);
        if (inserted) CHECK(v->a == 7u);
        v->a = static_cast<std::uint32_t>(step);
        ref[key].a = static_cast<std::uint32_t>(step);
      } else if (o < 8) {
        REQUIRE(m.erase(key) == (ref.erase(key) == 1));
      } else {
        const Val* v = m.find(key);
        const auto it = ref.find(key);
        REQUIRE((v != nullptr) == (it != ref.end()));
        if (v) CHECK(v->a == it->second.a);
      }
      if (step % 4999 == 0) check_same(m, ref);
    }
    check_same(m, ref);
    CHECK(m.capacity() >= 2 * m.size());  // load stays at most 1/2
    // Erase everything: the table must end empty and still answer.
    for (const auto& kv : ref) REQUIRE(m.erase(kv.first));
    CHECK(m.empty());
    CHECK(m.find(fastlo::pack_key_unchecked(0, 0, 0)) == nullptr);
  }
}

TEST_CASE("VoxelHashMap: the empty marker is never a key, clear and reserve", "[detail]") {
  Map m;
  CHECK(m.find(Map::kEmpty) == nullptr);  // also on an empty table
  CHECK_FALSE(m.erase(Map::kEmpty));
  for (int i = 0; i < 100; ++i) m.insert(fastlo::pack_key_unchecked(i, -i, 2 * i)).first->a = i;
  CHECK(m.find(Map::kEmpty) == nullptr);  // empty slots carry ~0 and must not match it
  CHECK_FALSE(m.erase(Map::kEmpty));
  CHECK(m.size() == 100);
  m.reserve(10000);
  CHECK(m.capacity() >= 20000);
  CHECK(m.size() == 100);
  for (int i = 0; i < 100; ++i) {
    const Val* v = m.find(fastlo::pack_key_unchecked(i, -i, 2 * i));
    REQUIRE(v != nullptr);
    CHECK(v->a == static_cast<std::uint32_t>(i));
  }
  const std::size_t cap = m.capacity();
  m.clear();
  CHECK(m.empty());
  CHECK(m.capacity() == cap);  // clear keeps the table
  CHECK(m.find(fastlo::pack_key_unchecked(1, -1, 2)) == nullptr);
  CHECK(m.insert(fastlo::pack_key_unchecked(1, -1, 2)).second);
  CHECK(m.size() == 1);
  for (int i = 0; i < 100; ++i) m.insert(fastlo::pack_key_unchecked(i, i, i));
  CHECK(m.size() == 101);
  CHECK(m.capacity() == cap);
  for (int i = 0; i < 100; ++i) CHECK(m.find(fastlo::pack_key_unchecked(i, i, i)) != nullptr);
}
