# Firmware core tests: OI parser, odometry, moves/turns, docking, battery, watchdog, host
# protocol handling. A fake Create (rig.h) and a fake 1 ms clock drive the real core.
add_executable(test_core test_oi.cpp test_odom.cpp test_motion.cpp test_dock.cpp test_link.cpp
               test_sign.cpp)
target_link_libraries(test_core PRIVATE pipeless_core GTest::gtest_main m)
target_compile_options(test_core PRIVATE -Wall -Wextra -Werror)
include(GoogleTest)
gtest_discover_tests(test_core)
