# One small program per job. Optional dependencies: yaml-cpp and CLI11 (Debian packages).
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)

# fastlo_add_example(name [LIBS ...]): builds examples/<name>.cpp when the file exists.
function(fastlo_add_example name)
  cmake_parse_arguments(A "" "" "LIBS" ${ARGN})
  set(src "${CMAKE_CURRENT_SOURCE_DIR}/${name}.cpp")
  if(NOT EXISTS "${src}")
    return()
  endif()
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE fastlo::fastlo ${A_LIBS})
  target_include_directories(${name} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/common")
  fastlo_private_flags(${name})
endfunction()

fastlo_add_example(fastlo_kitti LIBS yaml-cpp CLI11::CLI11 Threads::Threads)
fastlo_add_example(fastlo_mid360 LIBS yaml-cpp CLI11::CLI11 Threads::Threads)
fastlo_add_example(fastlo_eval LIBS CLI11::CLI11)
fastlo_add_example(fastlo_simulate LIBS CLI11::CLI11)
fastlo_add_example(custom_point_type)
fastlo_add_example(custom_kernel)
