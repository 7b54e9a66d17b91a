# Native (host) unit tests of the firmware core and codecs: GoogleTest from Debian, via ctest.
# Each area keeps its tests in its own subfolder with its own CMakeLists.txt:
#   protocol/  frame codec, COBS, CRC, golden vectors, staleness of the generated codec
#   crypto/    SHA-256 and HMAC-SHA256 (FIPS 180-4, RFC 4231)
#   core/      OI parser, odometry, moves, docking, battery, watchdog (fake clock)
cmake_minimum_required(VERSION 3.16)
project(pipeless_native C CXX)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(GTest REQUIRED)
enable_testing()

get_filename_component(REPO_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)
set(FW_SRC ${REPO_ROOT}/firmware/src)

# The portable core exactly as it is flashed: every C file in firmware/src.
file(GLOB FW_CORE_SOURCES CONFIGURE_DEPENDS ${FW_SRC}/*.c)
add_library(pipeless_core STATIC ${FW_CORE_SOURCES})
target_include_directories(pipeless_core PUBLIC ${FW_SRC})
target_compile_options(pipeless_core PRIVATE -Wall -Wextra -Werror -pedantic)

foreach(area protocol core crypto)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
