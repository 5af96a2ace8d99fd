add_library(starcal_calibrate src/calibrate.cpp src/export.cpp)
target_include_directories(starcal_calibrate PUBLIC include)
target_link_libraries(starcal_calibrate PUBLIC starcal_core)
# `#pragma omp simd` in the pair loops, with no OpenMP runtime.
target_compile_options(starcal_calibrate PRIVATE -fopenmp-simd)
