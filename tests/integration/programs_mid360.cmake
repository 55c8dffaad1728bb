# The test runs the example programs fastlo_mid360 and fastlo_simulate: build them first when they are part of the build.
foreach(_prog fastlo_mid360 fastlo_simulate)
  if(TARGET ${_prog})
    add_dependencies(${tgt} ${_prog})
  endif()
endforeach()
