# libFuzzer targets, one per reader; included from the top level with -DFASTLO_BUILD_FUZZERS=ON.
# scripts/fuzz.sh configures, builds and runs them; docs/fuzzing.md says how to run them longer.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "FASTLO_BUILD_FUZZERS needs clang++ (libFuzzer): configure with "
                      "-DCMAKE_CXX_COMPILER=clang++")
endif()

set(FASTLO_FUZZ_SANITIZERS "fuzzer,address,undefined" CACHE STRING
    "-fsanitize= list for the fuzz targets")

# Each target parses one format from memory (the buffer parsers behind the file readers); the
# YAML config target comes with the config reader (see docs/fuzzing.md).
set(_fastlo_fuzz_targets kitti_bin calib kitti_poses tum ply pcd)
foreach(t IN LISTS _fastlo_fuzz_targets)
  add_executable(fuzz_${t} fuzz_${t}.cpp)
  target_link_libraries(fuzz_${t} PRIVATE fastlo::fastlo)
  fastlo_private_flags(fuzz_${t})
  target_compile_options(fuzz_${t} PRIVATE -g -fsanitize=${FASTLO_FUZZ_SANITIZERS}
                         -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=${FASTLO_FUZZ_SANITIZERS})
endforeach()

# Binary seed inputs are generated, never committed: make_seeds writes them with the library's
# own writers into <build>/tests/fuzz/seeds/<target>/. Text seeds live in corpus/<target>/.
add_executable(fuzz_make_seeds make_seeds.cpp)
target_link_libraries(fuzz_make_seeds PRIVATE fastlo::fastlo)
fastlo_private_flags(fuzz_make_seeds)
set(_seed_stamp "${CMAKE_CURRENT_BINARY_DIR}/seeds/.stamp")
add_custom_command(OUTPUT "${_seed_stamp}"
  COMMAND fuzz_make_seeds "${CMAKE_CURRENT_BINARY_DIR}/seeds"
  COMMAND ${CMAKE_COMMAND} -E touch "${_seed_stamp}"
  DEPENDS fuzz_make_seeds
  COMMENT "Writing fuzz seed inputs")
add_custom_target(fuzz_seeds ALL DEPENDS "${_seed_stamp}")

# fuzz_config: the example programs' YAML config loader (examples/common/config_yaml.hpp), which
# needs yaml-cpp. Seeds: corpus/config/; keywords: dict/config.dict.
find_package(yaml-cpp QUIET)
if(TARGET yaml-cpp)
  add_executable(fuzz_config fuzz_config.cpp)
  target_link_libraries(fuzz_config PRIVATE fastlo::fastlo yaml-cpp)
  target_include_directories(fuzz_config PRIVATE "${PROJECT_SOURCE_DIR}/examples/common")
  fastlo_private_flags(fuzz_config)
  target_compile_options(fuzz_config PRIVATE -g -fsanitize=${FASTLO_FUZZ_SANITIZERS}
                         -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_link_options(fuzz_config PRIVATE -fsanitize=${FASTLO_FUZZ_SANITIZERS})
endif()
