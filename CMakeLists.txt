cmake_minimum_required(VERSION 3.25)
project(starcal LANGUAGES CXX VERSION 0.1.0)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(STARCAL_WERROR "Treat compiler warnings as errors" OFF)
option(STARCAL_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(STARCAL_BUILD_TESTS "Build the tests" ON)
option(STARCAL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(STARCAL_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
option(STARCAL_BUILD_PYTHON "Build the Python module (python/, docs/python.md)" ON)

# The static libraries are linked into the Python module (a shared object) as well as the CLI.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
add_compile_options(-Wall -Wextra -Wpedantic)
if(STARCAL_WERROR)
  add_compile_options(-Werror)
endif()
if(STARCAL_SANITIZE OR STARCAL_FUZZ)
  # Undefined behaviour stops the program, so a test cannot pass over it.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()
if(STARCAL_FUZZ)
  # Coverage instrumentation in the libraries too, not only in the fuzz targets: without it
  # libFuzzer sees none of the code it is exercising and mutates blind.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc calib3d)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
# OpenImageIO's own CMake config needs python3-imath and openimageio-tools; pkg-config does not.
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
find_package(PNG REQUIRED)

# Where the bundled catalog and sensor presets live, so the binary finds them from any directory.
set(STARCAL_ASSET_DIR "${CMAKE_CURRENT_SOURCE_DIR}/assets")

add_subdirectory(core)
add_subdirectory(render)
add_subdirectory(detect)
add_subdirectory(identify)
add_subdirectory(calibrate)
add_subdirectory(pipeline)
add_subdirectory(report)
add_subdirectory(app)
if(STARCAL_BUILD_PYTHON)
  add_subdirectory(python)
endif()

enable_testing()
if(STARCAL_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(STARCAL_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(STARCAL_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
