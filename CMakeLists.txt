cmake_minimum_required(VERSION 3.16...3.25)

# The version lives once, in include/fastlo/version.hpp.
file(STRINGS "${CMAKE_CURRENT_SOURCE_DIR}/include/fastlo/version.hpp" _fastlo_ver
     REGEX "^#define FASTLO_VERSION_(MAJOR|MINOR|PATCH) ")
foreach(_part MAJOR MINOR PATCH)
  string(REGEX MATCH "FASTLO_VERSION_${_part} ([0-9]+)" _m "${_fastlo_ver}")
  set(_FASTLO_${_part} "${CMAKE_MATCH_1}")
endforeach()

project(fastlo
  VERSION ${_FASTLO_MAJOR}.${_FASTLO_MINOR}.${_FASTLO_PATCH}
  DESCRIPTION "Header-only LiDAR odometry and SLAM"
  LANGUAGES CXX)

if(CMAKE_PROJECT_NAME STREQUAL PROJECT_NAME)
  set(FASTLO_IS_TOP ON)
else()
  set(FASTLO_IS_TOP OFF)
endif()

option(FASTLO_BUILD_TESTS "Build the tests" ${FASTLO_IS_TOP})
option(FASTLO_BUILD_EXAMPLES "Build the example programs" ${FASTLO_IS_TOP})
option(FASTLO_BUILD_BENCHMARKS "Build the Google Benchmark programs" OFF)
option(FASTLO_BUILD_FUZZERS "Build libFuzzer targets (clang only)" OFF)
option(FASTLO_NATIVE "Compile our own programs with -march=native" ON)
option(FASTLO_INSTALL "Generate the install target" ${FASTLO_IS_TOP})

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")

include(GNUInstallDirs)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nanoflann REQUIRED)
find_package(tsl-robin-map REQUIRED)

add_library(fastlo INTERFACE)
add_library(fastlo::fastlo ALIAS fastlo)
target_compile_features(fastlo INTERFACE cxx_std_17)
target_include_directories(fastlo INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(fastlo INTERFACE Eigen3::Eigen nanoflann::nanoflann tsl::robin_map)

include(fastloWarnings)

if(FASTLO_INSTALL)
  include(CMakePackageConfigHelpers)
  install(TARGETS fastlo EXPORT fastloTargets)
  install(DIRECTORY include/fastlo DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT fastloTargets NAMESPACE fastlo::
          DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/fastlo)
  configure_package_config_file(cmake/fastloConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/fastloConfig.cmake
    INSTALL_DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/fastlo)
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/fastloConfigVersion.cmake
    VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/fastloConfig.cmake
                ${CMAKE_CURRENT_BINARY_DIR}/fastloConfigVersion.cmake
          DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/fastlo)
endif()

if(FASTLO_BUILD_EXAMPLES OR FASTLO_BUILD_TESTS)
  add_subdirectory(examples)
endif()
if(FASTLO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(FASTLO_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(FASTLO_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()

# Targets compiled at -O0 whatever the build type (scripts/ci_sanitize.sh: tests that take long
# to compile and next to nothing to run). The flag goes after the build type's, so it wins.
set(FASTLO_O0_TARGETS "" CACHE STRING "Targets compiled at -O0 (a ;-list)")
foreach(_target IN LISTS FASTLO_O0_TARGETS)
  if(NOT TARGET ${_target})
    message(FATAL_ERROR "FASTLO_O0_TARGETS: no target ${_target}")
  endif()
  target_compile_options(${_target} PRIVATE -O0)
endforeach()
