# libFuzzer targets: each reader must turn any input into a result or an InputError, never a
# crash, a hang, undefined behaviour or an unbounded allocation; detection must take any frame.
foreach(target fuzz_image_loader fuzz_json_readers fuzz_catalog fuzz_detect)
  add_executable(${target} ${target}.cpp)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${target} PRIVATE starcal_core)
endforeach()
target_link_libraries(fuzz_detect PRIVATE starcal_detect)
