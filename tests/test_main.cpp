// The tests' main: Google Test's, with the leak check of sanitizer builds done before exit
// (starcal/leak_check.hpp says why).
#include <gtest/gtest.h>

#include "starcal/leak_check.hpp"

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  const int status = RUN_ALL_TESTS();
  return starcal::checkLeaksBeforeExit(status);
}
