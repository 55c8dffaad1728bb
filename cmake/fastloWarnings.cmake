# Warning and optimisation flags for fastlo's own targets (tests, examples, benchmarks).
# Never applied to the fastlo INTERFACE target: consumers choose their own flags.
function(fastlo_private_flags target)
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Werror
      -Wno-error=deprecated-declarations)
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      # GCC 12 reports false positives inside its own AVX-512 intrinsics headers (via Eigen).
      target_compile_options(${target} PRIVATE -Wno-maybe-uninitialized)
    endif()
    if(FASTLO_NATIVE)
      target_compile_options(${target} PRIVATE -march=native)
    endif()
  endif()
endfunction()
