# The test runs the example program(s) fastlo_kitti: build them first when they are part of the build.
foreach(_prog fastlo_kitti)
  if(TARGET ${_prog})
    add_dependencies(${tgt} ${_prog})
  endif()
endforeach()
