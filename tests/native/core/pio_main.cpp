// main() for `pio test -e native` (PlatformIO's googletest runner wants the test to own
// main). The CMake build links GTest::gtest_main instead and does not compile this file.
#ifdef PL_PIO_TEST_MAIN
#include <gtest/gtest.h>

int main(int argc, char **argv)
{
    ::testing::InitGoogleTest(&argc, argv);
    return RUN_ALL_TESTS();
}
#endif
