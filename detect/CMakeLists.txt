add_library(starcal_detect src/background.cpp src/detect.cpp src/centroid.cpp src/gaussian_fit.cpp src/streaks.cpp src/detect_eval.cpp)
target_include_directories(starcal_detect PUBLIC include)
target_link_libraries(starcal_detect PUBLIC starcal_core)
# `#pragma omp simd` reductions in the per-pixel loops, with no OpenMP runtime.
target_compile_options(starcal_detect PRIVATE -fopenmp-simd)
