// SPDX-License-Identifier: MIT
// detail::VoxelHashMap (the SurfelMap's level-0 table) against std::unordered_map: random
// inserts, finds and erases, including erases inside probe runs that wrap around the end of a
// small table, where a wrong backward shift loses keys. detail::BrickIndex (the SurfelMap's
// cell index) the same way, across brick borders at negative coordinates and through bricks
// emptied, freed and reused.
#include <fastlo/core/voxel_key.hpp>
#include <fastlo/detail/brick_index.hpp>
#include <fastlo/detail/reserve.hpp>
#include <fastlo/detail/voxel_index_table.hpp>
#include <fastlo/detail/voxel_hash_map.hpp>

#include <catch2/catch.hpp>

#include <array>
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

TEST_CASE("BrickIndex: insert, find, erase (and find_box) agree with std::unordered_map",
          "[detail]") {
  using fastlo::detail::BrickIndex;
  std::mt19937_64 rng(777);
  // Coordinates -6..5 on each axis: bricks -2..1, so floor division and the in-brick slot are
  // exercised on both sides of zero; a small grid empties and refills its bricks often.
  std::uniform_int_distribution<int> coord(-6, 5);
  std::uniform_int_distribution<int> op(0, 9);
  BrickIndex b;
  std::unordered_map<std::uint64_t, std::uint32_t> ref;
  auto check_all = [&] {
    REQUIRE(b.size() == ref.size());
    for (int x = -6; x <= 5; ++x)
      for (int y = -6; y <= 5; ++y)
        for (int z = -6; z <= 5; ++z) {
          const auto it = ref.find(fastlo::pack_key_unchecked(x, y, z));
          const std::uint32_t want = it == ref.end() ? BrickIndex::kNone : it->second;
          REQUIRE(b.find(x, y, z) == want);
          // find_box: the 3 x 3 x 3 box, dz fastest, within one brick or across two an axis.
          std::array<std::uint32_t, 27> box;
          b.find_box(x, y, z, box);
          int k = 0;
          for (int dx = -1; dx <= 1; ++dx)
            for (int dy = -1; dy <= 1; ++dy)
              for (int dz = -1; dz <= 1; ++dz, ++k)
                REQUIRE(box[k] == b.find(x + dx, y + dy, z + dz));
          // find_faces: the cell and its six face neighbours, across brick faces too.
          std::array<std::uint32_t, 7> faces;
          b.find_faces(x, y, z, faces);
          REQUIRE(faces[0] == want);
          for (int d = 0; d < 3; ++d)
            for (int s = 0; s < 2; ++s) {
              int n[3] = {x, y, z};
              n[d] += s ? 1 : -1;
              REQUIRE(faces[1 + 2 * d + s] == b.find(n[0], n[1], n[2]));
            }
        }
  };
  for (int step = 0; step < 60000; ++step) {
    const int x = coord(rng), y = coord(rng), z = coord(rng);
    const std::uint64_t key = fastlo::pack_key_unchecked(x, y, z);
    const int o = op(rng);
    if (o < 5) {
      const auto [slot, inserted] = b.insert(x, y, z);
      REQUIRE(inserted == (ref.count(key) == 0));
      if (inserted) {
        CHECK(*slot == BrickIndex::kNone);
        *slot = static_cast<std::uint32_t>(step);
        ref[key] = static_cast<std::uint32_t>(step);
      } else {
        CHECK(*slot == ref[key]);
      }
    } else if (o < 9) {
      const auto it = ref.find(key);
      REQUIRE(b.erase(x, y, z) == (it == ref.end() ? BrickIndex::kNone : it->second));
      if (it != ref.end()) ref.erase(it);
    } else {
      const auto it = ref.find(key);
      REQUIRE(b.find(x, y, z) == (it == ref.end() ? BrickIndex::kNone : it->second));
    }
    if (step % 9999 == 0) check_all();
  }
  check_all();
  // Empty it: every brick freed; then refill, reusing them, and clear.
  for (const auto& kv : ref) {
    const fastlo::VoxelKey k = fastlo::unpack_key(kv.first);
    REQUIRE(b.erase(k.x, k.y, k.z) == kv.second);
  }
  ref.clear();
  CHECK(b.empty());
  check_all();
  for (std::uint32_t i = 0; i < 50; ++i) {
    const int c = static_cast<int>(i);
    *b.insert(c - 25, 2 * c - 50, -c).first = i;
  }
  CHECK(b.size() == 50);
  for (std::uint32_t i = 0; i < 50; ++i) {
    const int c = static_cast<int>(i);
    CHECK(b.find(c - 25, 2 * c - 50, -c) == i);
  }
  CHECK(b.find(-26, 0, 0) == BrickIndex::kNone);
  b.clear();
  CHECK(b.empty());
  CHECK(b.find(0, 0, 0) == BrickIndex::kNone);
  CHECK(b.insert(0, 0, 0).second);
  // find_faces at the ends of the key range: the neighbour beyond it is absent, not wrapped.
  using fastlo::kKeyMax;
  using fastlo::kKeyMin;
  *b.insert(0, 0, 0).first = 7;
  *b.insert(kKeyMax, 0, 0).first = 1;
  *b.insert(kKeyMax - 1, 0, 0).first = 2;
  *b.insert(kKeyMin, 0, 0).first = 3;
  *b.insert(kKeyMin + 1, 0, 0).first = 4;
  std::array<std::uint32_t, 7> f;
  b.find_faces(kKeyMax, 0, 0, f);
  CHECK(f == std::array<std::uint32_t, 7>{1, 2, BrickIndex::kNone, BrickIndex::kNone,
                                          BrickIndex::kNone, BrickIndex::kNone, BrickIndex::kNone});
  b.find_faces(kKeyMin, 0, 0, f);
  CHECK(f == std::array<std::uint32_t, 7>{3, BrickIndex::kNone, 4, BrickIndex::kNone,
                                          BrickIndex::kNone, BrickIndex::kNone, BrickIndex::kNone});
  b.find_faces(0, 0, 1, f);
  CHECK(f == std::array<std::uint32_t, 7>{BrickIndex::kNone, BrickIndex::kNone, BrickIndex::kNone,
                                          BrickIndex::kNone, BrickIndex::kNone, 7,
                                          BrickIndex::kNone});
}

TEST_CASE("VoxelIndexTable::reserve keeps the frame's keys, reserve_touched the elements",
          "[detail]") {
  using fastlo::detail::VoxelIndexTable;
  auto key = [](int i) { return fastlo::pack_key_unchecked(i, -3 * i, i / 7); };
  // A fresh table, reserved and then used without a reset(), and reserved before its first
  // reset(): both must start empty (fresh slots carry stamp 0).
  for (bool reset_first : {false, true}) {
    VoxelIndexTable t;
    t.reserve(5000);
    if (reset_first) t.reset(10);
    for (int i = 0; i < 3000; ++i) {
      const auto [v, inserted] = t.find_or_insert(key(i), static_cast<std::uint32_t>(i));
      REQUIRE(inserted);
      CHECK(v == static_cast<std::uint32_t>(i));
    }
    CHECK(t.size() == 3000);
    // Reserved further mid-frame: every key keeps its value, and none is new.
    t.reserve(100000);
    CHECK(t.size() == 3000);
    for (int i = 0; i < 3000; ++i) {
      const auto [v, inserted] = t.find_or_insert(key(i), 7);
      CHECK_FALSE(inserted);
      CHECK(v == static_cast<std::uint32_t>(i));
    }
    t.reset(10);  // the next frame starts empty
    CHECK(t.size() == 0);
    CHECK(t.find_or_insert(key(5), 9).second);
  }

  std::vector<int> v = {4, 5, 6};
  fastlo::detail::reserve_touched(v, 1000, -1);
  CHECK(v.capacity() >= 1000);
  CHECK(v == std::vector<int>{4, 5, 6});
  const int* data = v.data();
  for (int i = 0; i < 997; ++i) v.push_back(i);
  CHECK(v.data() == data);  // no reallocation up to the reserved size
  fastlo::detail::reserve_touched(v, 10, -1);  // smaller: nothing changes
  CHECK(v.size() == 1000);
  CHECK(v[3] == 0);
}
