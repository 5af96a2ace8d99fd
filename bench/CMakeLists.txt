find_package(benchmark REQUIRED)

function(starcal_bench name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE starcal_core starcal_render starcal_detect starcal_identify
                        starcal_calibrate benchmark::benchmark)
endfunction()

starcal_bench(bench_render bench_render.cpp)
starcal_bench(bench_detect bench_detect.cpp)
starcal_bench(bench_identify_calibrate bench_identify_calibrate.cpp)
target_link_libraries(bench_identify_calibrate PRIVATE starcal_pipeline)
target_compile_definitions(bench_identify_calibrate PRIVATE STARCAL_REAL_FRAMES_DEFAULT="${CMAKE_SOURCE_DIR}/assets/real-frames")
starcal_bench(bench_narrow_fields bench_narrow_fields.cpp)
# Not a Google Benchmark: the sizes and build times of the databases for a range of fields.
add_executable(database_sizes database_sizes.cpp)
target_link_libraries(database_sizes PRIVATE starcal_pipeline)
