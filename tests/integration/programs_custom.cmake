# The test runs the example program(s) custom_point_type custom_kernel: build them first when they are part of the build.
foreach(_prog custom_point_type custom_kernel)
  if(TARGET ${_prog})
    add_dependencies(${tgt} ${_prog})
  endif()
endforeach()
