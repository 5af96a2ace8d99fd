add_executable(starcal main.cpp commands.cpp run_command.cpp cli_common.cpp)
target_link_libraries(starcal PRIVATE starcal_pipeline starcal_report CLI11::CLI11 Threads::Threads)
# The binary lives at build/starcal, as the README promises.
set_target_properties(starcal PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}")
target_compile_definitions(starcal PRIVATE STARCAL_VERSION="${PROJECT_VERSION}")
