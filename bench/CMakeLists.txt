find_package(benchmark REQUIRED)
get_filename_component(FASTLO_DEFAULT_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)
# One program per file: bench/<stem>.cpp -> bench_<stem>.
file(GLOB _srcs CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
foreach(src IN LISTS _srcs)
  get_filename_component(stem "${src}" NAME_WE)
  add_executable(bench_${stem} ${src})
  target_link_libraries(bench_${stem} PRIVATE fastlo::fastlo benchmark::benchmark_main)
  target_include_directories(bench_${stem} PRIVATE "${PROJECT_SOURCE_DIR}/examples/common"
                                                   "${PROJECT_SOURCE_DIR}/tests/support")
  target_compile_definitions(bench_${stem} PRIVATE
    FASTLO_DEFAULT_DATA_DIR="${FASTLO_DEFAULT_DATA_DIR}")
  fastlo_private_flags(bench_${stem})
endforeach()
# bench_regimes runs the programs' configuration (examples/common/config_yaml.hpp).
find_package(yaml-cpp REQUIRED)
target_link_libraries(bench_regimes PRIVATE yaml-cpp)
