#pragma once
// In AddressSanitizer builds, the leak check runs when main is done, not at exit. At exit the
// libraries tear down: log4cplus (which OpenImageIO loads through OpenVDB) stops its four pool
// threads then, and LeakSanitizer's at-exit scan, racing with threads that are exiting, now and
// then dies with "Tracer caught signal 11" (google/sanitizers#1353) and fails a passing test.
// Once the check has run, LeakSanitizer skips the one at exit. Elsewhere this does nothing.
#if defined(__SANITIZE_ADDRESS__)
#include <sanitizer/lsan_interface.h>
#endif

namespace starcal {

inline int checkLeaksBeforeExit(int exit_status) {
#if defined(__SANITIZE_ADDRESS__)
  __lsan_do_leak_check();
#endif
  return exit_status;
}

}  // namespace starcal
