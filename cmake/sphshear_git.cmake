# Writes the build-provenance header: SPHSHEAR_GIT_COMMIT, the full commit hash of the source tree, with
# "-dirty" appended when tracked files differ from it (`git status --porcelain --untracked-files=no` is not
# empty), or "unknown" outside a git checkout or without git. The file is rewritten only when its content
# changes, so that a build at the same commit recompiles nothing.
#
#   cmake -DSOURCE_DIR=<tree> -DOUTPUT=<file> [-DGIT_EXECUTABLE=<git>] -P sphshear_git.cmake
#
# The top-level CMakeLists.txt runs it at configure time and at every build (target sphshear_git).
if(NOT SOURCE_DIR OR NOT OUTPUT)
  message(FATAL_ERROR "sphshear_git.cmake: SOURCE_DIR and OUTPUT are required")
endif()

set(_commit "unknown")
if(NOT GIT_EXECUTABLE)
  find_program(GIT_EXECUTABLE git)
endif()
if(GIT_EXECUTABLE)
  execute_process(COMMAND "${GIT_EXECUTABLE}" -C "${SOURCE_DIR}" rev-parse --verify HEAD
                  RESULT_VARIABLE _rc OUTPUT_VARIABLE _hash ERROR_QUIET OUTPUT_STRIP_TRAILING_WHITESPACE)
  if(_rc EQUAL 0 AND _hash MATCHES "^[0-9a-f]+$")
    set(_commit "${_hash}")
    execute_process(COMMAND "${GIT_EXECUTABLE}" -C "${SOURCE_DIR}" status --porcelain --untracked-files=no
                    RESULT_VARIABLE _rc OUTPUT_VARIABLE _status ERROR_QUIET OUTPUT_STRIP_TRAILING_WHITESPACE)
    if(NOT _rc EQUAL 0)
      set(_commit "unknown")
    elseif(NOT _status STREQUAL "")
      string(APPEND _commit "-dirty")
    endif()
  endif()
endif()

set(_content "// Generated at build time by cmake/sphshear_git.cmake: the commit the build's sources are at.
#pragma once

// Full commit hash of the source tree, \"-dirty\" appended when tracked files differ from it; \"unknown\"
// outside a git checkout or without git.
#define SPHSHEAR_GIT_COMMIT \"${_commit}\"
")
set(_old "")
if(EXISTS "${OUTPUT}")
  file(READ "${OUTPUT}" _old)
endif()
if(NOT _old STREQUAL _content)
  file(WRITE "${OUTPUT}" "${_content}")
endif()
