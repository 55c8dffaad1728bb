// A downstream program: find_package(fastlo), a point type of its own, one library call.
#include <fastlo/fastlo.hpp>

#include <cstdio>
#include <vector>

struct MyPoint {
  float p[3];
};

template <>
struct fastlo::PointTraits<MyPoint> {
  static constexpr bool kDefined = true;
  static float x(const MyPoint& q) { return q.p[0]; }
  static float y(const MyPoint& q) { return q.p[1]; }
  static float z(const MyPoint& q) { return q.p[2]; }
};

int main() {
  std::vector<MyPoint> pts;
  for (int i = 0; i < 100; ++i) pts.push_back({{0.01f * i, 0.f, 0.f}});
  const fastlo::Vec6d xi = (fastlo::Vec6d() << 1, 2, 3, 0.1, 0.2, 0.3).finished();
  const auto back = fastlo::se3::log(fastlo::se3::exp(xi));
  if ((back - xi).norm() > 1e-9) return 1;
  std::printf("fastlo %d.%d.%d consumer ok, first x = %.2f\n", fastlo::kVersionMajor,
              fastlo::kVersionMinor, fastlo::kVersionPatch, fastlo::point::x(pts[1]));
  return 0;
}
