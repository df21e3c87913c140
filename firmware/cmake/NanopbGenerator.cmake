# The nanopb generator, pinned to 0.4.9.1: the version PlatformIO's Nanopb library runs for the
# Due, so the native build, the Cortex-M3 size build and the Due generate the same code (and
# rig.options' enum_intsize, which 0.4.7 lacks, makes every enum one byte everywhere). The C
# runtime stays Debian's 0.4.7 (libnanopb-dev natively, its sources on ARM): the generated code's
# header version (PB_PROTO_HEADER_VERSION 40) is the same. If RIG_NANOPB_GENERATOR is not given:
# the project venv's generator (scripts/setup installs nanopb==0.4.9.1 there), else a venv with
# nanopb==0.4.9.1 and its protobuf dependency made once in the build tree.
set(RIG_NANOPB_VERSION 0.4.9.1)
set(RIG_NANOPB_GENERATOR "" CACHE FILEPATH "nanopb_generator ${RIG_NANOPB_VERSION}")

if(NOT RIG_NANOPB_GENERATOR AND EXISTS ${RIG_REPO_DIR}/.venv/bin/nanopb_generator)
  set(RIG_NANOPB_GENERATOR ${RIG_REPO_DIR}/.venv/bin/nanopb_generator CACHE FILEPATH
      "nanopb_generator ${RIG_NANOPB_VERSION}" FORCE)
endif()
if(NOT RIG_NANOPB_GENERATOR)
  set(_venv ${CMAKE_BINARY_DIR}/nanopb-venv)
  if(NOT EXISTS ${_venv}/bin/nanopb_generator)
    find_package(Python3 REQUIRED COMPONENTS Interpreter)
    message(STATUS "Installing nanopb==${RIG_NANOPB_VERSION} into ${_venv}")
    execute_process(COMMAND ${Python3_EXECUTABLE} -m venv ${_venv} RESULT_VARIABLE _rc)
    if(_rc EQUAL 0)
      execute_process(COMMAND ${_venv}/bin/pip install --quiet --disable-pip-version-check
                              nanopb==${RIG_NANOPB_VERSION} RESULT_VARIABLE _rc)
    endif()
    if(NOT _rc EQUAL 0)
      message(FATAL_ERROR "could not install nanopb==${RIG_NANOPB_VERSION} into ${_venv}; "
                          "run scripts/setup first, or pass "
                          "-DRIG_NANOPB_GENERATOR=/path/to/nanopb_generator (${RIG_NANOPB_VERSION})")
    endif()
  endif()
  set(RIG_NANOPB_GENERATOR ${_venv}/bin/nanopb_generator CACHE FILEPATH
      "nanopb_generator ${RIG_NANOPB_VERSION}" FORCE)
endif()

execute_process(COMMAND ${RIG_NANOPB_GENERATOR} --version OUTPUT_VARIABLE _version
                OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _rc)
if(NOT _rc EQUAL 0 OR NOT _version STREQUAL "nanopb-${RIG_NANOPB_VERSION}")
  message(FATAL_ERROR "${RIG_NANOPB_GENERATOR} reports '${_version}', need "
                      "nanopb-${RIG_NANOPB_VERSION}, the Due build's generator")
endif()

# rig_nanopb_generate(<sources var> <include dir var> <proto> <options>)
# The source is C++ (.pb.cpp): rig.options gives the enums an underlying type (enum_intsize).
function(rig_nanopb_generate sources_var include_var proto options)
  get_filename_component(_name ${proto} NAME_WE)
  get_filename_component(_dir ${proto} DIRECTORY)
  set(_out ${CMAKE_BINARY_DIR}/proto)
  add_custom_command(
    OUTPUT ${_out}/${_name}.pb.cpp ${_out}/${_name}.pb.h
    COMMAND ${CMAKE_COMMAND} -E make_directory ${_out}
    COMMAND ${RIG_NANOPB_GENERATOR} -q -S .cpp --error-on-unmatched -I ${_dir} -D ${_out}
            -f ${options} ${proto}
    DEPENDS ${proto} ${options}
    COMMENT "nanopb: generating ${_name}.pb.cpp/.pb.h"
    VERBATIM)
  set(${sources_var} ${_out}/${_name}.pb.cpp PARENT_SCOPE)
  set(${include_var} ${_out} PARENT_SCOPE)
endfunction()
