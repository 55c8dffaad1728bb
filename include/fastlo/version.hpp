// SPDX-License-Identifier: MIT
#pragma once
/// The one place the version lives; CMake parses these three lines.
#define FASTLO_VERSION_MAJOR 0
#define FASTLO_VERSION_MINOR 1
#define FASTLO_VERSION_PATCH 0

#define FASTLO_VERSION (FASTLO_VERSION_MAJOR * 10000 + FASTLO_VERSION_MINOR * 100 + FASTLO_VERSION_PATCH)

namespace fastlo {
inline constexpr int kVersionMajor = FASTLO_VERSION_MAJOR;
inline constexpr int kVersionMinor = FASTLO_VERSION_MINOR;
inline constexpr int kVersionPatch = FASTLO_VERSION_PATCH;
}  // namespace fastlo
