add_executable(starcal main.cpp commands.cpp cli_common.cpp pipeline.cpp experiment.cpp svg.cpp inspect.cpp report.cpp run_pipeline.cpp)
target_link_libraries(starcal PRIVATE starcal_core starcal_render starcal_detect starcal_identify
                      starcal_calibrate starcal_pipeline CLI11::CLI11 Threads::Threads opencv_imgproc opencv_imgcodecs)
# The binary lives at build/starcal, as the README promises.
set_target_properties(starcal PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}")
target_compile_definitions(starcal PRIVATE STARCAL_VERSION="${PROJECT_VERSION}")
