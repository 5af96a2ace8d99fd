# The Python extension module `starcal` (docs/python.md): pybind11 bindings over the same libraries
# as the CLI, built into build/python/ and used with PYTHONPATH=build/python.
#
# The libraries are static and are linked into a shared object here, so they must be compiled as
# position-independent code. The top-level CMakeLists.txt needs, before add_subdirectory(core):
#
#   set(CMAKE_POSITION_INDEPENDENT_CODE ON)
#
# and, after add_subdirectory(app) and before add_subdirectory(tests) (tests/python/ctest.cmake
# registers its test only when this directory made the target):
#
#   option(STARCAL_BUILD_PYTHON "Build the Python module (python/, needs pybind11-dev and python3-dev)" ON)
#   if(STARCAL_BUILD_PYTHON)
#     add_subdirectory(python)
#   endif()

# A module built with the sanitizers needs their runtime preloaded into python3 to load at all.
if(STARCAL_SANITIZE OR STARCAL_FUZZ)
  message(STATUS "Python module: not built with the sanitizers (python3 would need their runtime preloaded)")
  return()
endif()
if(NOT CMAKE_POSITION_INDEPENDENT_CODE)
  message(FATAL_ERROR "python/: the static libraries must be position-independent to be linked into the module: "
                      "add set(CMAKE_POSITION_INDEPENDENT_CODE ON) to the top-level CMakeLists.txt before add_subdirectory(core)")
endif()

# Debian's python3: the interpreter python3-numpy, python3-pytest and python3-pybind11 are
# installed for, whatever python3 comes first on PATH (pyenv, conda). A module is built for one
# interpreter; -DPython3_EXECUTABLE=... chooses another.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python interpreter the starcal module is built for")
endif()
find_package(Python3 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
# Found after Python3, pybind11 uses that interpreter (its FindPython mode).
find_package(pybind11 2.6 CONFIG REQUIRED)

# NO_EXTRAS: no link-time optimisation (minutes of linking on two cores for nothing measurable:
# the time is spent in the libraries) and no stripping; hidden visibility stays.
pybind11_add_module(starcal_python NO_EXTRAS
  src/module.cpp
  src/arrays.cpp
  src/camera.cpp
  src/sky.cpp
  src/calibration.cpp
  src/frames.cpp)
target_link_libraries(starcal_python PRIVATE starcal_pipeline)
target_compile_definitions(starcal_python PRIVATE STARCAL_VERSION="${PROJECT_VERSION}")
# The libraries' symbols stay inside the module: another extension module in the same process
# (with its own Eigen, OpenCV or nlohmann_json) can neither see nor replace them.
target_link_options(starcal_python PRIVATE "LINKER:--exclude-libs,ALL")
set_target_properties(starcal_python PROPERTIES
  OUTPUT_NAME starcal
  LIBRARY_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/python")

# The type stub beside the module, where type checkers and IDEs look for it.
add_custom_command(TARGET starcal_python POST_BUILD
  COMMAND ${CMAKE_COMMAND} -E copy_if_different "${CMAKE_CURRENT_SOURCE_DIR}/starcal.pyi" "${CMAKE_BINARY_DIR}/python/starcal.pyi"
  VERBATIM)

# FITS and the other OpenImageIO formats are read by the plugin starcal_image_io, which core opens
# from $STARCAL_IMAGE_PLUGIN, else beside the executable (for Python that is /usr/bin, where it is
# not), else from where this build put it (build/libstarcal_image_io.so: a path compiled into
# core). A module used from this build finds it there; a copy moved elsewhere needs
# STARCAL_IMAGE_PLUGIN, and without it reading a FITS raises ValueError naming the places looked.
# PNG, JPEG and TIFF never need it.
add_dependencies(starcal_python starcal_image_io)

# The interpreter the tests must run the module with (tests/python/ctest.cmake).
set(STARCAL_PYTHON_EXECUTABLE "${Python3_EXECUTABLE}" CACHE INTERNAL "The Python the starcal module was built for")
