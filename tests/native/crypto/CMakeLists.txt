# SHA-256 and HMAC-SHA256 of the firmware core against published vectors (FIPS 180-4
# examples, RFC 4231); the randomized comparison with Python's hashlib is a host test
# (tests/host/protocol/test_sha256_native.py) on the SIL library.
add_executable(test_crypto test_sha256.cpp)
target_link_libraries(test_crypto PRIVATE pipeless_core GTest::gtest_main)
target_compile_options(test_crypto PRIVATE -Wall -Wextra -Werror)
include(GoogleTest)
gtest_discover_tests(test_crypto)
