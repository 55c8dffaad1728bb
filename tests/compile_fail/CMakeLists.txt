# Each file here must NOT compile, and the compiler's output must contain the text given on its
# first line after "// EXPECT: ". The targets are excluded from the normal build; ctest builds
# them one by one.
file(GLOB _srcs CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
foreach(src IN LISTS _srcs)
  get_filename_component(stem "${src}" NAME_WE)
  file(STRINGS "${src}" _first LIMIT_COUNT 1)
  string(REGEX REPLACE "^// EXPECT: " "" _expect "${_first}")
  add_executable(cf_${stem} EXCLUDE_FROM_ALL ${src})
  target_link_libraries(cf_${stem} PRIVATE fastlo::fastlo)
  add_test(NAME "compile_fail: ${stem}"
    COMMAND ${CMAKE_COMMAND} --build ${PROJECT_BINARY_DIR} --target cf_${stem}
    WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
  set_tests_properties("compile_fail: ${stem}" PROPERTIES
    PASS_REGULAR_EXPRESSION "${_expect}")
endforeach()
