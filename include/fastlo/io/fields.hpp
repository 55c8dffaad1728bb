// SPDX-License-Identifier: MIT
#pragma once
/// Implementation helpers shared by the PLY and PCD readers: scalar types, the mapping from field
/// names to point attributes, and the one place where a record becomes a point (or is dropped).
/// Not part of the public API.
///
/// Field names, first match wins in this order:
///   intensity: intensity, scalar_intensity, reflectivity, reflectance
///   time:      timestamp, offset_time, t, time
///   ring:      ring
/// Time units: a time field stored as an integer type is nanoseconds (Livox offset_time and
/// Ouster t are uint32 ns) and is multiplied by 1e-9; one stored as float or double is seconds.
/// A ring is passed on only when PointTraits<P> has static set_ring(P&, std::uint16_t).
#include <fastlo/io/text.hpp>
#include <fastlo/point/traits.hpp>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

namespace fastlo::io::detail {

enum class Scalar : std::uint8_t { kI8, kU8, kI16, kU16, kI32, kU32, kI64, kU64, kF32, kF64 };

inline std::size_t scalar_size(Scalar s) {
  switch (s) {
    case Scalar::kI8:
    case Scalar::kU8: return 1;
    case Scalar::kI16:
    case Scalar::kU16: return 2;
    case Scalar::kI32:
    case Scalar::kU32:
    case Scalar::kF32: return 4;
    default: return 8;
  }
}
inline bool scalar_is_integer(Scalar s) { return s != Scalar::kF32 && s != Scalar::kF64; }

inline bool host_is_little_endian() {
  const std::uint16_t one = 1;
  unsigned char b;
  std::memcpy(&b, &one, 1);
  return b == 1;
}

template <class U>
U load_bytes(const char* p, bool swap) {
  U u;
  std::memcpy(&u, p, sizeof(U));
  if (swap) {
    unsigned char b[sizeof(U)];
    std::memcpy(b, &u, sizeof(U));
    for (std::size_t i = 0; i < sizeof(U) / 2; ++i) std::swap(b[i], b[sizeof(U) - 1 - i]);
    std::memcpy(&u, b, sizeof(U));
  }
  return u;
}

/// Reads one stored value (unaligned; byte-swapped when swap) as a double.
inline double load_scalar(const char* p, Scalar s, bool swap) {
  switch (s) {
    case Scalar::kI8: return static_cast<std::int8_t>(*p);
    case Scalar::kU8: return static_cast<unsigned char>(*p);
    case Scalar::kI16: return static_cast<std::int16_t>(load_bytes<std::uint16_t>(p, swap));
    case Scalar::kU16: return load_bytes<std::uint16_t>(p, swap);
    case Scalar::kI32: return static_cast<std::int32_t>(load_bytes<std::uint32_t>(p, swap));
    case Scalar::kU32: return load_bytes<std::uint32_t>(p, swap);
    case Scalar::kI64:
      return static_cast<double>(static_cast<std::int64_t>(load_bytes<std::uint64_t>(p, swap)));
    case Scalar::kU64: return static_cast<double>(load_bytes<std::uint64_t>(p, swap));
    case Scalar::kF32: {
      const std::uint32_t u = load_bytes<std::uint32_t>(p, swap);
      float f;
      std::memcpy(&f, &u, 4);
      return f;
    }
    case Scalar::kF64: {
      const std::uint64_t u = load_bytes<std::uint64_t>(p, swap);
      double d;
      std::memcpy(&d, &u, 8);
      return d;
    }
  }
  return 0.0;
}

/// The point attributes a reader fills, in the order of Layout::slots.
enum Role : int { kX, kY, kZ, kIntensity, kTime, kRing, kRoles };

/// Where each attribute is found in a record. `where` is a byte offset (binary) or a value index
/// (ascii); `scale` turns integer nanoseconds into seconds.
struct Slot {
  bool present = false;
  Scalar type = Scalar::kF32;
  std::size_t where = 0;
  double scale = 1.0;
};

struct Layout {
  Slot slots[kRoles];
  int rank[kRoles] = {0, 0, 0, 99, 99, 0};

  /// Offers a field; it takes the attribute it names unless a better-ranked field has it.
  void offer(std::string_view name, Scalar type, std::size_t where) {
    static constexpr std::string_view kIntensityNames[] = {"intensity", "scalar_intensity",
                                                           "reflectivity", "reflectance"};
    static constexpr std::string_view kTimeNames[] = {"timestamp", "offset_time", "t", "time"};
    int role = -1, r = 0;
    if (name == "x") role = kX;
    else if (name == "y") role = kY;
    else if (name == "z") role = kZ;
    else if (name == "ring") role = kRing;
    for (int i = 0; i < 4; ++i) {
      if (name == kIntensityNames[i]) role = kIntensity, r = i;
      if (name == kTimeNames[i]) role = kTime, r = i;
    }
    if (role < 0) return;
    Slot& s = slots[role];
    if (s.present && rank[role] <= r) return;
    rank[role] = r;
    s = Slot{true, type, where, 1.0};
    if (role == kTime && scalar_is_integer(type)) s.scale = 1e-9;
  }
  /// The name of the first of x, y, z that no field provides, or empty.
  std::string_view missing_xyz() const {
    if (!slots[kX].present) return "x";
    if (!slots[kY].present) return "y";
    if (!slots[kZ].present) return "z";
    return {};
  }
};

template <class T, class = void>
struct has_set_ring : std::false_type {};
template <class T>
struct has_set_ring<T, std::void_t<decltype(PointTraits<T>::set_ring(std::declval<T&>(),
                                                                     std::uint16_t{}))>>
    : std::true_type {};

/// Appends the point made of v (indexed by Role, already scaled), or counts it as dropped when a
/// value is not finite.
template <class P>
void emit_point(std::vector<P>& out, const Layout& layout, const double (&v)[kRoles],
                std::size_t& dropped) {
  const float x = static_cast<float>(v[kX]);
  const float y = static_cast<float>(v[kY]);
  const float z = static_cast<float>(v[kZ]);
  const float i = static_cast<float>(v[kIntensity]);
  const bool has_i = layout.slots[kIntensity].present;
  const bool has_t = layout.slots[kTime].present;
  if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z) ||
      (has_i && !std::isfinite(i)) || (has_t && !std::isfinite(v[kTime]))) {
    ++dropped;
    return;
  }
  P p = point::make<P>(x, y, z);
  if (has_i) point::set_intensity(p, i);
  if (has_t) point::set_time(p, v[kTime]);
  if constexpr (has_set_ring<P>::value) {
    if (layout.slots[kRing].present && v[kRing] >= 0.0 && v[kRing] <= 65535.0)
      PointTraits<P>::set_ring(p, static_cast<std::uint16_t>(v[kRing]));
  }
  out.push_back(p);
}

/// The fields a writer stores for P: x y z always, intensity and time when P has them.
template <class P>
struct WrittenFields {
  static constexpr bool kIntensity = point::has_intensity_v<P>;
  static constexpr bool kTime = point::has_time_v<P>;
};

/// Appends v's bytes in little-endian order.
template <class T>
void append_le(std::string& s, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (!host_is_little_endian())
    for (std::size_t k = 0; k < sizeof(T) / 2; ++k) std::swap(b[k], b[sizeof(T) - 1 - k]);
  s.append(b, sizeof(T));
}

/// Appends one record of P in the writers' binary layout (float x y z [float intensity]
/// [double time], little-endian).
template <class P>
void append_binary_record(std::string& s, const P& p) {
  append_le(s, point::x(p));
  append_le(s, point::y(p));
  append_le(s, point::z(p));
  if constexpr (WrittenFields<P>::kIntensity) append_le(s, point::intensity(p));
  if constexpr (WrittenFields<P>::kTime) append_le(s, point::time(p));
}

/// Appends one record of P in the writers' ascii layout, values separated by spaces.
template <class P>
void append_ascii_record(std::string& s, const P& p) {
  append_real(s, point::x(p));
  s += ' ';
  append_real(s, point::y(p));
  s += ' ';
  append_real(s, point::z(p));
  if constexpr (WrittenFields<P>::kIntensity) {
    s += ' ';
    append_real(s, point::intensity(p));
  }
  if constexpr (WrittenFields<P>::kTime) {
    s += ' ';
    append_real(s, point::time(p));
  }
  s += '\n';
}

/// Parses an ascii value for a slot: as float when the field is float (so that the text of a
/// float reads back as exactly that float), else as double; then applies the slot's scale.
inline bool parse_slot_value(std::string_view tok, const Slot& slot, double& out) {
  bool ok;
  if (slot.type == Scalar::kF32) {
    float f = 0.f;
    ok = parse_real(tok, f);
    out = f;
  } else {
    ok = parse_real(tok, out);
  }
  out *= slot.scale;
  return ok;
}

}  // namespace fastlo::io::detail
