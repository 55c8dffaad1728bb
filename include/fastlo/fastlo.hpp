// SPDX-License-Identifier: MIT
#pragma once
/// Everything fastlo offers, in one include. Optional parallel parts (TBB) are not included here.
#include <fastlo/version.hpp>
#include <fastlo/core/assert.hpp>
#include <fastlo/core/lie.hpp>
#include <fastlo/core/types.hpp>
#include <fastlo/core/voxel_key.hpp>
#include <fastlo/point/traits.hpp>
#include <fastlo/point/types.hpp>
