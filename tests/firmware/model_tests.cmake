# The model helper's additions to the native firmware build (included from
# firmware/CMakeLists.txt after the rig_core target). The model's GoogleTest sources
# (test_model*.cpp) are already picked up by the core's tests/firmware/test_*.cpp glob; this
# adds the libFuzzer target over the frame assembler and dispatcher:
#
#   CC=clang CXX=clang++ cmake -S firmware -B build/fuzz -G Ninja -DRIG_FUZZ=ON
#   cmake --build build/fuzz --target fuzz_frames      # scripts/fuzz-frames does this
include_guard(GLOBAL)

option(RIG_FUZZ "Build the libFuzzer target fuzz_frames (needs clang)" OFF)
if(NOT RIG_FUZZ)
  return()
endif()
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "RIG_FUZZ needs clang (libFuzzer): configure with CXX=clang++ CC=clang")
endif()

set(_rig_fuzz_tests ${CMAKE_CURRENT_LIST_DIR})
set(RIG_FUZZ_SANITIZERS "-fsanitize=address,undefined;-fno-sanitize-recover=undefined" CACHE
    STRING "Sanitizer flags of the fuzz build (a ;-list)")
set(_rig_sanitizers ${RIG_FUZZ_SANITIZERS})
# The core is instrumented for coverage and sanitizers too, or the fuzzer would be blind to it;
# clang's extra warnings must not stop a fuzz build.
target_compile_options(rig_core PRIVATE -fsanitize=fuzzer-no-link ${_rig_sanitizers} -g
                       -Wno-error)
add_executable(fuzz_frames ${_rig_fuzz_tests}/fuzz_frames.cpp)
target_include_directories(fuzz_frames PRIVATE ${_rig_fuzz_tests})
target_link_libraries(fuzz_frames PRIVATE rig_core)
target_compile_options(fuzz_frames PRIVATE -fsanitize=fuzzer ${_rig_sanitizers} -g)
target_link_options(fuzz_frames PRIVATE -fsanitize=fuzzer ${_rig_sanitizers})
