// EXPECT: docs/customization.md#point-types
// A struct with no fastlo::PointTraits specialisation must be rejected with one readable message.
#include <fastlo/point/types.hpp>

struct NotAPoint {
  float a, b, c;
};

int main() {
  NotAPoint p{1, 2, 3};
  return static_cast<int>(fastlo::point::x(p));
}
