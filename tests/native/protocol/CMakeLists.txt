# Protocol codec tests: CRC/COBS, every golden vector in protocol/vectors, the stream
# decoder, the `since` (minor-version) rules of the generator, and staleness of the
# committed generated codec.
find_package(nlohmann_json 3 REQUIRED)

if(EXISTS ${REPO_ROOT}/.venv/bin/python)
  set(PL_PYTHON ${REPO_ROOT}/.venv/bin/python)
else()
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  set(PL_PYTHON ${Python3_EXECUTABLE})
endif()

add_executable(test_protocol test_crc_cobs.cpp test_vectors.cpp test_stream.cpp)
target_link_libraries(test_protocol PRIVATE pipeless_core GTest::gtest_main
                      nlohmann_json::nlohmann_json)
target_compile_definitions(test_protocol PRIVATE
                           PL_VECTORS_DIR="${REPO_ROOT}/protocol/vectors")
target_compile_options(test_protocol PRIVATE -Wall -Wextra -Werror)

# The generator on a small definition with `since` fields, built into its own test so
# the optional-field code paths are compiled and exercised even while messages.yaml has
# none. Only the generated unpack/pack code is linked (plus pl_frame.h's inline helpers).
set(SINCE_DIR ${CMAKE_CURRENT_BINARY_DIR}/since_gen)
add_custom_command(
  OUTPUT ${SINCE_DIR}/protocol_gen.h ${SINCE_DIR}/protocol_gen.c
  COMMAND ${CMAKE_COMMAND} -E make_directory ${SINCE_DIR}
  COMMAND ${PL_PYTHON} ${REPO_ROOT}/protocol/gen_c.py
          --spec ${CMAKE_CURRENT_SOURCE_DIR}/since_test.yaml --out-dir ${SINCE_DIR}
  DEPENDS ${REPO_ROOT}/protocol/gen_c.py ${CMAKE_CURRENT_SOURCE_DIR}/since_test.yaml
          ${REPO_ROOT}/host/pipeless/protocol/spec.py
  COMMENT "generating the since-test codec")
add_executable(test_protocol_since test_since.cpp ${SINCE_DIR}/protocol_gen.c)
set_source_files_properties(${SINCE_DIR}/protocol_gen.c PROPERTIES LANGUAGE C)
target_include_directories(test_protocol_since PRIVATE ${SINCE_DIR} ${FW_SRC})
target_compile_options(test_protocol_since PRIVATE -Wall -Wextra -Werror)
target_link_libraries(test_protocol_since PRIVATE GTest::gtest_main)

include(GoogleTest)
gtest_discover_tests(test_protocol)
gtest_discover_tests(test_protocol_since)

add_test(NAME protocol_gen_not_stale
         COMMAND ${PL_PYTHON} ${REPO_ROOT}/protocol/gen_c.py --check)

# The protocol code builds for the Mega with avr-gcc 5.4 (-pedantic -Werror) and uses no
# static RAM. avr-gcc comes with the firmware toolchain (APT_PACKAGES gcc-avr avr-libc).
find_program(AVR_GCC avr-gcc)
if(AVR_GCC)
  add_test(NAME protocol_avr_build_no_static_ram
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/avr_check.sh ${FW_SRC}
                   ${CMAKE_CURRENT_BINARY_DIR}/avr_check)
else()
  message(WARNING "avr-gcc not found: protocol_avr_build_no_static_ram not run")
endif()
