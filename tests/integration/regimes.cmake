# test_regimes takes the programs' configuration from examples/common/config_yaml.hpp: link yaml-cpp.
find_package(yaml-cpp REQUIRED)
target_link_libraries(${tgt} PRIVATE yaml-cpp)
