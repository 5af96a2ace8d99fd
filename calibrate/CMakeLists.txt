add_library(starcal_calibrate
  src/angle_errors.cpp
  src/combine.cpp
  src/export.cpp
  src/normal_sums.cpp
  src/pair_diagnostics.cpp
  src/pair_system.cpp
  src/policy.cpp
  src/quality.cpp
  src/sandwich.cpp
  src/solver.cpp
  src/star_selection.cpp)
target_include_directories(starcal_calibrate PUBLIC include)
target_link_libraries(starcal_calibrate PUBLIC starcal_core)
# `#pragma omp simd` in the pair loops, with no OpenMP runtime.
target_compile_options(starcal_calibrate PRIVATE -fopenmp-simd)
# sqrt need not set errno (its arguments are sums of squares), so that pair loops with it vectorise.
target_compile_options(starcal_calibrate PRIVATE -fno-math-errno)
# No code here reads floating-point exception flags, so the compiler may compute both sides of a
# select (e.g. a Huber weight's division) and vectorise the loop; values are unchanged.
target_compile_options(starcal_calibrate PRIVATE -fno-trapping-math)
