#include "../gtest_main.inc"
