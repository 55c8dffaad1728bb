# The test runs the example program(s) fastlo_mid360: build them first when they are part of the build.
foreach(_prog fastlo_mid360)
  if(TARGET ${_prog})
    add_dependencies(${tgt} ${_prog})
  endif()
endforeach()
