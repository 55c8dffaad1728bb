find_package(Catch2 2 REQUIRED)
include(Catch)

# Where the shared real data lives by default; FASTLO_DATA_DIR overrides it at run time.
get_filename_component(FASTLO_DEFAULT_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)

add_library(fastlo_catch_main OBJECT support/catch_main.cpp)
target_link_libraries(fastlo_catch_main PUBLIC Catch2::Catch2)
target_compile_features(fastlo_catch_main PUBLIC cxx_std_17)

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
    catch_discover_tests(${tgt} TEST_PREFIX "${stem}: "
      PROPERTIES SKIP_REGULAR_EXPRESSION "SKIPPED:")
  endforeach()
endfunction()

file(MAKE_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}/tmp")
fastlo_add_test_dir(unit)
fastlo_add_test_dir(integration)

add_subdirectory(compile_fail)
add_subdirectory(consumer)
