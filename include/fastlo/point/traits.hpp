// SPDX-License-Identifier: MIT
#pragma once
/// Point traits: how fastlo reads (and, for readers, writes) a user's point type.
///
/// Algorithms never touch a point's members; they call the free functions in fastlo::point,
/// which forward to fastlo::PointTraits<P>. Adapt your own struct with one specialisation (see
/// docs/customization.md#point-types):
///
///   template <> struct fastlo::PointTraits<MyPoint> {
///     static constexpr bool kDefined = true;
///     static float x(const MyPoint& p) { return p.pos[0]; }   // required: x, y, z
///     static float y(const MyPoint& p) { return p.pos[1]; }
///     static float z(const MyPoint& p) { return p.pos[2]; }
///     static float intensity(const MyPoint& p) { return p.i; } // optional
///     static double time(const MyPoint& p) { return p.t; }     // optional, seconds
///     static void set_xyz(MyPoint& p, float x, float y, float z); // optional: lets readers fill it
///     static void set_intensity(MyPoint& p, float v);              // optional
///     static void set_time(MyPoint& p, double t);                  // optional
///   };
///
/// Optional members are detected; absent ones fall back (intensity 0, time 0, setters no-ops).
#include <type_traits>
#include <utility>

#include <Eigen/Core>

namespace fastlo {

/// Primary template: not a point. Specialise it for your type and set kDefined = true.
template <class P, class Enable = void>
struct PointTraits {
  static constexpr bool kDefined = false;
};

/// Eigen fixed 3-vectors (float and double) are points out of the box.
template <class S>
struct PointTraits<Eigen::Matrix<S, 3, 1>, std::enable_if_t<std::is_floating_point_v<S>>> {
  static constexpr bool kDefined = true;
  using V = Eigen::Matrix<S, 3, 1>;
  static float x(const V& p) { return static_cast<float>(p[0]); }
  static float y(const V& p) { return static_cast<float>(p[1]); }
  static float z(const V& p) { return static_cast<float>(p[2]); }
  static void set_xyz(V& p, float x, float y, float z) { p = V(S(x), S(y), S(z)); }
};

namespace point {
namespace detail {
template <class T, class = void>
struct has_intensity : std::false_type {};
template <class T>
struct has_intensity<T, std::void_t<decltype(PointTraits<T>::intensity(std::declval<const T&>()))>>
    : std::true_type {};
template <class T, class = void>
struct has_time : std::false_type {};
template <class T>
struct has_time<T, std::void_t<decltype(PointTraits<T>::time(std::declval<const T&>()))>>
    : std::true_type {};
template <class T, class = void>
struct has_set_xyz : std::false_type {};
template <class T>
struct has_set_xyz<T, std::void_t<decltype(PointTraits<T>::set_xyz(std::declval<T&>(), 0.f, 0.f,
                                                                   0.f))>> : std::true_type {};
template <class T, class = void>
struct has_set_intensity : std::false_type {};
template <class T>
struct has_set_intensity<
    T, std::void_t<decltype(PointTraits<T>::set_intensity(std::declval<T&>(), 0.f))>>
    : std::true_type {};
template <class T, class = void>
struct has_set_time : std::false_type {};
template <class T>
struct has_set_time<T, std::void_t<decltype(PointTraits<T>::set_time(std::declval<T&>(), 0.0))>>
    : std::true_type {};
}  // namespace detail

/// True when P has a PointTraits specialisation.
template <class P>
inline constexpr bool is_point_v = PointTraits<std::remove_cv_t<P>>::kDefined;
template <class P>
inline constexpr bool has_intensity_v = detail::has_intensity<P>::value;
template <class P>
inline constexpr bool has_time_v = detail::has_time<P>::value;
/// True when readers can construct a P (PointTraits<P>::set_xyz exists).
template <class P>
inline constexpr bool is_writable_v = detail::has_set_xyz<P>::value;

/// The one check at every entry point that takes a user point type.
template <class P>
constexpr void require_point() {
  static_assert(is_point_v<P>,
                "fastlo: this type is not a point type: specialise fastlo::PointTraits<P> with "
                "kDefined = true and static x(), y(), z() accessors (see "
                "docs/customization.md#point-types)");
}

template <class P>
inline float x(const P& p) {
  require_point<P>();
  return PointTraits<P>::x(p);
}
template <class P>
inline float y(const P& p) {
  require_point<P>();
  return PointTraits<P>::y(p);
}
template <class P>
inline float z(const P& p) {
  require_point<P>();
  return PointTraits<P>::z(p);
}
/// Position as a float 3-vector.
template <class P>
inline Eigen::Vector3f position(const P& p) {
  require_point<P>();
  return Eigen::Vector3f(PointTraits<P>::x(p), PointTraits<P>::y(p), PointTraits<P>::z(p));
}
/// Intensity, or 0 when P has none.
template <class P>
inline float intensity(const P& p) {
  if constexpr (has_intensity_v<P>) {
    return static_cast<float>(PointTraits<P>::intensity(p));
  } else {
    (void)p;
    return 0.0f;
  }
}
/// Per-point time in seconds, or 0 when P has none.
template <class P>
inline double time(const P& p) {
  if constexpr (has_time_v<P>) {
    return static_cast<double>(PointTraits<P>::time(p));
  } else {
    (void)p;
    return 0.0;
  }
}
/// Build a P from coordinates (requires PointTraits<P>::set_xyz).
template <class P>
inline P make(float x, float y, float z) {
  require_point<P>();
  static_assert(is_writable_v<P>,
                "fastlo: readers need to construct this point type: add static "
                "set_xyz(P&, float, float, float) to fastlo::PointTraits<P> (see "
                "docs/customization.md#point-types)");
  P p{};
  PointTraits<P>::set_xyz(p, x, y, z);
  return p;
}
template <class P>
inline void set_intensity(P& p, float v) {
  if constexpr (detail::has_set_intensity<P>::value) {
    PointTraits<P>::set_intensity(p, v);
  } else {
    (void)p;
    (void)v;
  }
}
template <class P>
inline void set_time(P& p, double t) {
  if constexpr (detail::has_set_time<P>::value) {
    PointTraits<P>::set_time(p, t);
  } else {
    (void)p;
    (void)t;
  }
}
/// Copy position with another position, keeping the other fields.
template <class P>
inline void set_position(P& p, float x, float y, float z) {
  PointTraits<P>::set_xyz(p, x, y, z);
}

}  // namespace point
}  // namespace fastlo
