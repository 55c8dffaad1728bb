find_package(Catch2 2 REQUIRED)
include(Catch)

# Where the shared real data lives by default; FASTLO_DATA_DIR overrides it at run time.
get_filename_component(FASTLO_DEFAULT_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)

add_library(fastlo_catch_main OBJECT support/catch_main.cpp)
target_link_libraries(fastlo_catch_main PUBLIC Catch2::Catch2)
target_compile_features(fastlo_catch_main PUBLIC cxx_std_17)

# The longest-running test programs (several seconds a case in Release, minutes under the
# sanitizers) get a ctest COST so that `ctest -j` starts them first instead of leaving one of
# them to run alone at the end (a clean build has no timing history for ctest to go by).
# Longest first:
set(FASTLO_LONG_TESTS regimes slam_loop odometry_sim registration_policies hard_inputs loop_detector
    loop_descriptor_adapter programs_kitti)

# One executable per file in unit/ and integration/, so each can be built on its own:
#   cmake --build build --target test_<stem>
function(fastlo_add_test_dir dir)
  file(GLOB _srcs CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*.cpp")
  foreach(src IN LISTS _srcs)
    get_filename_component(stem "${src}" NAME_WE)
    set(tgt "test_${stem}")
    add_executable(${tgt} ${src} $<TARGET_OBJECTS:fastlo_catch_main>)
    target_link_libraries(${tgt} PRIVATE fastlo::fastlo Catch2::Catch2)
    target_include_directories(${tgt} PRIVATE
      "${CMAKE_CURRENT_SOURCE_DIR}/support" "${PROJECT_SOURCE_DIR}/examples/common")
    target_compile_definitions(${tgt} PRIVATE
      FASTLO_DEFAULT_DATA_DIR="${FASTLO_DEFAULT_DATA_DIR}"
      FASTLO_TEST_TMP_DIR="${CMAKE_CURRENT_BINARY_DIR}/tmp"
      FASTLO_EXAMPLES_BIN_DIR="${PROJECT_BINARY_DIR}/examples"
      FASTLO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    fastlo_private_flags(${tgt})
    if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${dir}/${stem}.cmake")
      include("${CMAKE_CURRENT_SOURCE_DIR}/${dir}/${stem}.cmake")
    endif()
    list(FIND FASTLO_LONG_TESTS "${stem}" _rank)
    set(_cost 0)
    if(_rank GREATER -1)
      math(EXPR _cost "100 - 10 * ${_rank}")  # the list's first starts first
    endif()
    # -w NoTests: a ctest entry whose name no longer selects its test case fails instead of
    # passing with nothing run (a ';' in a test name used to split it into two such entries).
    catch_discover_tests(${tgt} TEST_PREFIX "${stem}: " EXTRA_ARGS -w NoTests
      PROPERTIES SKIP_REGULAR_EXPRESSION "SKIPPED:" COST ${_cost})
  endforeach()
endfunction()

file(MAKE_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}/tmp")
fastlo_add_test_dir(unit)
fastlo_add_test_dir(integration)

# Every public header with every policy combination instantiated: checked by
# scripts/compile_matrix.sh (g++ -std=c++20), not part of the normal build.
add_library(fastlo_instantiate_all OBJECT EXCLUDE_FROM_ALL compile/instantiate_all.cpp)
target_link_libraries(fastlo_instantiate_all PRIVATE fastlo::fastlo)
fastlo_private_flags(fastlo_instantiate_all)

add_subdirectory(compile_fail)
add_subdirectory(consumer)
