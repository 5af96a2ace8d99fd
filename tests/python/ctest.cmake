# The Python module's tests (tests/python/test_starcal.py), run by ctest with the interpreter the
# module was built for, against the module in build/python/ and the starcal binary it is compared
# with. Included from tests/CMakeLists.txt, after STARCAL_REAL_FRAMES_DIR is set there:
#
#   include(${CMAKE_CURRENT_SOURCE_DIR}/python/ctest.cmake)
#
# Registered only when python/ made the module (not under the sanitizers, not with
# STARCAL_BUILD_PYTHON off). No cache or bytecode is written into the source tree.
if(TARGET starcal_python)
  add_test(NAME Python.ModuleAgreesWithTheCli
           COMMAND ${STARCAL_PYTHON_EXECUTABLE} -B -m pytest -q -p no:cacheprovider ${CMAKE_SOURCE_DIR}/tests/python
           WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
  set_tests_properties(Python.ModuleAgreesWithTheCli PROPERTIES
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;STARCAL_BINARY=$<TARGET_FILE:starcal>;STARCAL_REAL_FRAMES_DIR=${STARCAL_REAL_FRAMES_DIR}"
    TIMEOUT 900)
endif()
