# cmake -DIN=<compile_commands.json> -DOUT=<file> -DFILTER=<regex> -P compile_commands_to_list.cmake
# Writes one line per translation unit whose path matches FILTER: "<file>\t<its command line
# without the compiler, -std=, -o and -c>", for scripts/compile_matrix.sh.
file(READ "${IN}" json)
string(JSON n LENGTH "${json}")
math(EXPR last "${n} - 1")
set(lines "")
foreach(i RANGE ${last})
  string(JSON f GET "${json}" ${i} file)
  if(NOT f MATCHES "${FILTER}")
    continue()
  endif()
  string(JSON cmd GET "${json}" ${i} command)
  # A shell command line: drop the compiler in front and "-o <obj> -c <file>" at the end, and
  # any -std= switch; the rest (quoted definitions included) stays as the shell would see it.
  # (Not REGEX REPLACE "^...": CMake re-applies an anchored pattern after each match.)
  string(FIND "${cmd}" " " space)
  string(SUBSTRING "${cmd}" ${space} -1 flat)
  string(REGEX REPLACE " -o [^ ]+ -c [^ ]+$" "" flat "${flat}")
  string(REGEX REPLACE " -std=[^ ]+" "" flat "${flat}")
  string(APPEND lines "${f}\t${flat}\n")
endforeach()
file(WRITE "${OUT}" "${lines}")
