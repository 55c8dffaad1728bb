# test_config_yaml reads YAML through examples/common/config_yaml.hpp: link yaml-cpp.
find_package(yaml-cpp QUIET)
if(TARGET yaml-cpp)
  target_link_libraries(${tgt} PRIVATE yaml-cpp)
else()
  target_compile_definitions(${tgt} PRIVATE FASTLO_NO_YAML_CPP)
endif()
