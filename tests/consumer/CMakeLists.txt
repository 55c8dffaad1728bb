# Install fastlo into a scratch prefix, then configure, build and run a tiny downstream project
# that uses find_package(fastlo) and a point type of its own.
add_test(NAME "consumer: find_package"
  COMMAND ${CMAKE_COMMAND}
    -DFASTLO_SOURCE=${PROJECT_SOURCE_DIR}
    -DWORK=${CMAKE_CURRENT_BINARY_DIR}/work
    -DCXX=${CMAKE_CXX_COMPILER}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/run_consumer.cmake)
