# Native build of the firmware core (unit tests under ctest, the virtual Due) and, with
# cmake/arm-none-eabi.cmake as toolchain, a Cortex-M3 image of core + default model whose
# flash and RAM `arm-none-eabi-size -A` prints. See firmware/sim/README.md and proto/README.md.
cmake_minimum_required(VERSION 3.20)
project(rig_firmware C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_C_STANDARD 99)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

get_filename_component(RIG_REPO_DIR ${CMAKE_CURRENT_SOURCE_DIR}/.. ABSOLUTE)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(NanopbGenerator)

# ---------------------------------------------------------------- sources
# Every core source, including the model helper's src/model.cpp, and the default model tables.
file(GLOB RIG_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lib/rig_core/src/*.cpp)
file(GLOB RIG_MODEL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/model/*.c
     ${CMAKE_CURRENT_SOURCE_DIR}/model/*.cpp)

rig_nanopb_generate(RIG_PROTO_SOURCES RIG_PROTO_INCLUDE_DIR
                    ${RIG_REPO_DIR}/proto/rig.proto ${RIG_REPO_DIR}/proto/rig.options)

set(RIG_WARNINGS -Wall -Wextra -Werror)
# The model evaluation alone (model_eval under UBSan, model_eval_m3 under QEMU).
set(RIG_MODEL_CORE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/lib/rig_core/src/model.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/lib/rig_core/src/model_image.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/lib/rig_core/src/crc32.cpp)

# ---------------------------------------------------------------- Eigen
# The core's linear algebra (rig/eigen.hpp): Eigen 3.4.0 headers, Debian's libeigen3-dev for every
# CMake build (native and Cortex-M3), the same release as the Due's ArduinoEigen 0.3.2.
find_path(RIG_EIGEN_INCLUDE_DIR Eigen/Dense PATHS /usr/include/eigen3 NO_CMAKE_FIND_ROOT_PATH
          DOC "Eigen 3.4.0 headers (Debian: libeigen3-dev)")
if(NOT RIG_EIGEN_INCLUDE_DIR)
  message(FATAL_ERROR "Eigen 3.4.0 not found: install libeigen3-dev (scripts/setup does) or set "
                      "RIG_EIGEN_INCLUDE_DIR")
endif()
file(STRINGS ${RIG_EIGEN_INCLUDE_DIR}/Eigen/src/Core/util/Macros.h _rig_eigen_version
     REGEX "^#define EIGEN_(WORLD|MAJOR|MINOR)_VERSION [0-9]+")
string(REGEX REPLACE "[^0-9;]" "" _rig_eigen_version "${_rig_eigen_version}")
string(REPLACE ";" "." _rig_eigen_version "${_rig_eigen_version}")
if(NOT _rig_eigen_version STREQUAL "3.4.0")
  message(FATAL_ERROR "Eigen ${_rig_eigen_version} in ${RIG_EIGEN_INCLUDE_DIR}: the core is "
                      "pinned to Eigen 3.4.0 (ArduinoEigen 0.3.2 on the Due)")
endif()

# ---------------------------------------------------------------- nanopb runtime
if(CMAKE_CROSSCOMPILING)
  # The ARM build compiles the runtime from source: nanopb 0.4.7's pb_common.c, pb_decode.c,
  # pb_encode.c (same version as Debian's native libnanopb-dev and the pinned generator).
  set(RIG_NANOPB_RUNTIME_DIR ${RIG_REPO_DIR}/build/nanopb-0.4.7 CACHE PATH
      "Directory with nanopb 0.4.7 pb.h, pb_common.c, pb_decode.c, pb_encode.c")
  foreach(file pb.h pb_common.c pb_decode.c pb_encode.c)
    if(NOT EXISTS ${RIG_NANOPB_RUNTIME_DIR}/${file})
      message(FATAL_ERROR "nanopb runtime: ${RIG_NANOPB_RUNTIME_DIR}/${file} not found; set "
                          "RIG_NANOPB_RUNTIME_DIR to nanopb 0.4.7's source directory (scripts/nanopb-runtime "
                          "puts it in build/nanopb-0.4.7)")
    endif()
  endforeach()
  add_library(rig_nanopb STATIC ${RIG_NANOPB_RUNTIME_DIR}/pb_common.c
              ${RIG_NANOPB_RUNTIME_DIR}/pb_decode.c ${RIG_NANOPB_RUNTIME_DIR}/pb_encode.c)
  target_include_directories(rig_nanopb PUBLIC ${RIG_NANOPB_RUNTIME_DIR})
else()
  find_package(nanopb 0.4.7 CONFIG REQUIRED)  # Debian libnanopb-dev
  add_library(rig_nanopb INTERFACE)
  target_link_libraries(rig_nanopb INTERFACE nanopb::protobuf-nanopb-static)
endif()

# ---------------------------------------------------------------- core library
add_library(rig_core STATIC ${RIG_CORE_SOURCES} ${RIG_MODEL_SOURCES} ${RIG_PROTO_SOURCES})
target_include_directories(rig_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/lib/rig_core/include
                           ${RIG_PROTO_INCLUDE_DIR})
target_include_directories(rig_core SYSTEM PUBLIC ${RIG_EIGEN_INCLUDE_DIR})
if(NOT CMAKE_CROSSCOMPILING)
  # Native builds check that no model evaluation allocates (rig/eigen.hpp).
  target_compile_definitions(rig_core PUBLIC EIGEN_RUNTIME_NO_MALLOC)
endif()
target_link_libraries(rig_core PUBLIC rig_nanopb)
target_compile_options(rig_core PRIVATE $<$<COMPILE_LANGUAGE:CXX>:${RIG_WARNINGS}>)
# The model's float32 arithmetic must round step by step as the host's reference does
# (host/board_model/reference.py): no fused multiply-add, on any target.
target_compile_options(rig_core PUBLIC -ffp-contract=off)

if(CMAKE_CROSSCOMPILING)
  # ------------------------------------------------------------ Cortex-M3 size image
  add_executable(rig_size_image cmake/size_image/main.cpp)
  target_link_libraries(rig_size_image PRIVATE rig_core m)
  target_compile_options(rig_size_image PRIVATE ${RIG_WARNINGS})
  target_link_options(rig_size_image PRIVATE -specs=nano.specs -specs=nosys.specs -nostartfiles
                      -T${CMAKE_CURRENT_SOURCE_DIR}/cmake/size_image/sam3x8e.ld
                      -L${CMAKE_CURRENT_SOURCE_DIR}/lib/due_hal)
  set_target_properties(rig_size_image PROPERTIES SUFFIX ".elf")
  add_custom_command(TARGET rig_size_image POST_BUILD
    COMMAND ${CMAKE_SIZE} -A $<TARGET_FILE:rig_size_image>
    COMMAND ${CMAKE_COMMAND} -DELF=$<TARGET_FILE:rig_size_image> -DSIZE=${CMAKE_SIZE}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/PrintFlashRam.cmake
    VERBATIM)
  # ------------------------------------------------------------ model_eval on the Cortex-M3
  # The same model evaluation as the native tools/model_eval, run under QEMU (mps2-an385, a
  # Cortex-M3) with its files over semihosting: tests/rig/test_cortex_m3.py compares its
  # answers with the native build's bit for bit.
  add_executable(model_eval_m3 ${RIG_REPO_DIR}/tests/firmware/model_eval.cpp
                 cmake/qemu_m3/vectors.c ${RIG_MODEL_CORE_SOURCES})
  target_include_directories(model_eval_m3 PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/lib/rig_core/include)
  target_include_directories(model_eval_m3 SYSTEM PRIVATE ${RIG_EIGEN_INCLUDE_DIR})
  target_compile_options(model_eval_m3 PRIVATE ${RIG_WARNINGS} -ffp-contract=off)
  target_link_options(model_eval_m3 PRIVATE -specs=rdimon.specs
                      -T${CMAKE_CURRENT_SOURCE_DIR}/cmake/qemu_m3/qemu_m3.ld)
  set_target_properties(model_eval_m3 PROPERTIES SUFFIX ".elf")
  return()
endif()

# ---------------------------------------------------------------- native: tests, virtual Due
enable_testing()
find_package(GTest REQUIRED)
# The virtual Due's ports, in a library so the unit tests can check them too.
add_library(rig_sim_ports STATIC sim/pty_link.cpp sim/sim_ports.cpp)
target_include_directories(rig_sim_ports PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/sim)
target_link_libraries(rig_sim_ports PUBLIC rig_core)
target_compile_options(rig_sim_ports PRIVATE ${RIG_WARNINGS})

file(GLOB RIG_TEST_SOURCES CONFIGURE_DEPENDS ${RIG_REPO_DIR}/tests/firmware/test_*.cpp)
add_executable(rig_core_tests ${RIG_TEST_SOURCES})
target_include_directories(rig_core_tests PRIVATE ${RIG_REPO_DIR}/tests/firmware ${CMAKE_CURRENT_SOURCE_DIR}/lib/due_hal/include)
target_link_libraries(rig_core_tests PRIVATE rig_core rig_sim_ports GTest::gtest GTest::gtest_main)
target_compile_options(rig_core_tests PRIVATE ${RIG_WARNINGS})
include(GoogleTest)
gtest_discover_tests(rig_core_tests DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 60)
# The rig layer without the wire: its tests see the core's headers but not the generated
# rig.pb.h, so they fail to compile as soon as rig/rig.hpp (or a header it includes) includes it.
# The core is linked as an archive, not as the target, whose include directories carry rig.pb.h.
add_executable(rig_layer_tests ${RIG_REPO_DIR}/tests/firmware/rig_layer/test_rig_layer.cpp)
target_include_directories(rig_layer_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/lib/rig_core/include
                           ${RIG_REPO_DIR}/tests/firmware)
target_link_libraries(rig_layer_tests PRIVATE $<TARGET_FILE:rig_core> GTest::gtest GTest::gtest_main)
add_dependencies(rig_layer_tests rig_core)
target_compile_options(rig_layer_tests PRIVATE ${RIG_WARNINGS})
gtest_discover_tests(rig_layer_tests DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 60)
# The model helper's native additions (the libFuzzer target fuzz_frames, with -DRIG_FUZZ=ON).
include(${RIG_REPO_DIR}/tests/firmware/model_tests.cmake OPTIONAL)

# model_eval: the board's model evaluation as a filter for the Python agreement tests, and the
# same under UndefinedBehaviorSanitizer for the adversarial-target test.
add_executable(model_eval ${RIG_REPO_DIR}/tests/firmware/model_eval.cpp)
target_link_libraries(model_eval PRIVATE rig_core)
target_compile_options(model_eval PRIVATE ${RIG_WARNINGS})
add_executable(model_eval_ubsan ${RIG_REPO_DIR}/tests/firmware/model_eval.cpp ${RIG_MODEL_CORE_SOURCES})
target_include_directories(model_eval_ubsan PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/lib/rig_core/include)
target_include_directories(model_eval_ubsan SYSTEM PRIVATE ${RIG_EIGEN_INCLUDE_DIR})
target_compile_definitions(model_eval_ubsan PRIVATE EIGEN_RUNTIME_NO_MALLOC)
set(_rig_ubsan -fsanitize=undefined,float-cast-overflow -fno-sanitize-recover=all -fno-omit-frame-pointer)
target_compile_options(model_eval_ubsan PRIVATE ${RIG_WARNINGS} -ffp-contract=off ${_rig_ubsan})
target_link_options(model_eval_ubsan PRIVATE ${_rig_ubsan})
set_target_properties(model_eval model_eval_ubsan PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tools)

add_executable(virtual_due sim/main.cpp)
target_link_libraries(virtual_due PRIVATE rig_sim_ports)
target_compile_options(virtual_due PRIVATE ${RIG_WARNINGS})
# build/firmware/sim/virtual_due: where host/rig/virtual_due.py looks first.
set_target_properties(virtual_due PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/sim)

# The Cortex-M3 flash/RAM report: a separate cross build in <build>/cortex-m3.
set(RIG_NANOPB_RUNTIME_DIR ${RIG_REPO_DIR}/build/nanopb-0.4.7 CACHE PATH
    "nanopb 0.4.7 runtime sources for the Cortex-M3 build (firmware-size)")
add_custom_target(firmware-size
  COMMAND ${CMAKE_COMMAND} -S ${CMAKE_CURRENT_SOURCE_DIR} -B ${CMAKE_BINARY_DIR}/cortex-m3
          -G Ninja -DCMAKE_BUILD_TYPE=MinSizeRel
          -DCMAKE_TOOLCHAIN_FILE=${CMAKE_CURRENT_SOURCE_DIR}/cmake/arm-none-eabi.cmake
          -DRIG_NANOPB_GENERATOR=${RIG_NANOPB_GENERATOR}
          -DRIG_NANOPB_RUNTIME_DIR=${RIG_NANOPB_RUNTIME_DIR}
  COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR}/cortex-m3 -j2
  USES_TERMINAL VERBATIM)
