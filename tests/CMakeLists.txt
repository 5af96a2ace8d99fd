find_package(GTest REQUIRED)

# The real frames the tests read: the full development set (../shared/real-frames: five
# cameras) when it is beside the checkout, else the frames shipped in assets/real-frames (one
# camera, Apache-2.0), so that a clean clone runs every real-frame test too.
if(EXISTS "${CMAKE_SOURCE_DIR}/../shared/real-frames/INDEX.md")
  set(STARCAL_REAL_FRAMES_DIR "${CMAKE_SOURCE_DIR}/../shared/real-frames")
else()
  set(STARCAL_REAL_FRAMES_DIR "${CMAKE_SOURCE_DIR}/assets/real-frames")
endif()
message(STATUS "real frames for the tests: ${STARCAL_REAL_FRAMES_DIR}")
include(${CMAKE_CURRENT_SOURCE_DIR}/python/ctest.cmake)
include(GoogleTest)

function(starcal_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE starcal_core starcal_render starcal_detect starcal_identify
                        starcal_calibrate GTest::gtest_main opencv_calib3d)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

starcal_test(core_tests core/test_camera.cpp core/test_camera_models.cpp core/test_fisheye.cpp core/test_attitude.cpp core/test_catalog.cpp core/test_image_io.cpp
             core/test_json_roundtrip.cpp core/test_input_robustness.cpp core/test_deep_catalog.cpp
             core/test_image_date.cpp core/test_sky.cpp)
# The image tests write an 8-bit grey file directly.
target_link_libraries(core_tests PRIVATE PkgConfig::OIIO)
target_compile_definitions(core_tests PRIVATE STARCAL_REAL_FRAMES_DEFAULT="${STARCAL_REAL_FRAMES_DIR}")
# The WCS header is checked against WCSLIB, the reference implementation (Debian wcslib-dev).
pkg_check_modules(WCSLIB REQUIRED IMPORTED_TARGET wcslib)
starcal_test(wcs_tests core/test_wcs.cpp)
target_link_libraries(wcs_tests PRIVATE PkgConfig::WCSLIB)
starcal_test(render_tests render/test_render.cpp render/test_motion_and_clutter.cpp)
starcal_test(detect_tests detect/test_detect.cpp detect/test_streaks_and_hits.cpp)
starcal_test(identify_tests identify/test_identify.cpp identify/test_narrow_fields.cpp identify/test_fisheye_fields.cpp identify/test_pattern_cache.cpp identify/test_tracking.cpp
             identify/test_regressions.cpp)
# The regressions are frames of campaigns, simulated again through the per-frame path.
target_link_libraries(identify_tests PRIVATE starcal_pipeline)
starcal_test(calibrate_tests calibrate/test_calibrate.cpp calibrate/test_brown_conrady.cpp calibrate/test_fisheye.cpp calibrate/test_frame_passes.cpp calibrate/test_combine.cpp)

# The report in a real browser (needs Debian's chromium; skipped with a message without it).
add_test(NAME Report.RendersInHeadlessChromium
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/report/report_in_chromium.sh $<TARGET_FILE:starcal>
                 ${CMAKE_BINARY_DIR}/test-artifacts)
set_tests_properties(Report.RendersInHeadlessChromium PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)

starcal_test(cli_tests cli/test_cli.cpp cli/test_experiment_cli.cpp)
target_compile_definitions(cli_tests PRIVATE STARCAL_BINARY="$<TARGET_FILE:starcal>")
add_dependencies(cli_tests starcal)
add_test(NAME Run.InterruptedAndResumedEqualsUninterrupted
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/interrupt_resume.sh $<TARGET_FILE:starcal>)
set_tests_properties(Run.InterruptedAndResumedEqualsUninterrupted PROPERTIES TIMEOUT 300)

starcal_test(pipeline_tests pipeline/test_frames.cpp pipeline/test_frame_table.cpp pipeline/test_field_search.cpp pipeline/test_real_frames.cpp
             pipeline/test_paper_computation.cpp pipeline/test_output_failures.cpp
             pipeline/test_run_folder.cpp pipeline/test_requests.cpp pipeline/test_run_record.cpp
             pipeline/test_run_in_process.cpp pipeline/test_ground_test.cpp pipeline/test_tracked_runs.cpp)
target_link_libraries(pipeline_tests PRIVATE starcal_pipeline PkgConfig::WCSLIB)
target_compile_definitions(pipeline_tests PRIVATE STARCAL_REAL_FRAMES_DEFAULT="${STARCAL_REAL_FRAMES_DIR}")
add_test(NAME Readme.WorkedExampleForARealCameraRunsVerbatim
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/readme_worked_example.sh $<TARGET_FILE:starcal> ${CMAKE_SOURCE_DIR}/README.md)
set_tests_properties(Readme.WorkedExampleForARealCameraRunsVerbatim PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)

# A restructuring changes no number: outputs compared with ones recorded before it.
starcal_test(golden_tests cli/test_golden_outputs.cpp)
target_compile_definitions(golden_tests PRIVATE STARCAL_BINARY="$<TARGET_FILE:starcal>"
                           STARCAL_GOLDEN_DIR="${CMAKE_CURRENT_SOURCE_DIR}/golden")
add_dependencies(golden_tests starcal)

# Frame views: sidecars, legend, label layout.
starcal_test(report_tests report/test_inspect.cpp report/test_paper_table.cpp)
target_link_libraries(report_tests PRIVATE starcal_report)
add_test(NAME Run.FourShardsMergedEqualOneRun COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/shard_merge.sh $<TARGET_FILE:starcal>)
set_tests_properties(Run.FourShardsMergedEqualOneRun PROPERTIES TIMEOUT 300)
# The README's campaign recipes, taken from its text and run: GNU parallel, and Slurm on a
# one-node cluster the test starts (skipped, with the reason, where the packages or daemons are missing).
add_test(NAME Readme.ParallelRecipeMergesToOneRun
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/parallel_recipe.sh $<TARGET_FILE:starcal> ${CMAKE_SOURCE_DIR}/README.md)
set_tests_properties(Readme.ParallelRecipeMergesToOneRun PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
# The parallel recipe killed at random moments (SIGKILL or SIGTERM to it all, fsync sometimes
# slowed by strace) and recovered as the README says, 10 times: bench/interrupted_campaigns.sh
# scaled down (25 to 45 s on a shared 2-core machine; the timeout is for a sanitizer build, ~20
# times slower). Skipped without GNU parallel.
add_test(NAME Readme.InterruptedParallelCampaignsRecoverToOneRunsBytes
         COMMAND bash ${CMAKE_SOURCE_DIR}/bench/interrupted_campaigns.sh 10 $<TARGET_FILE:starcal> ${CMAKE_SOURCE_DIR}/README.md)
set_tests_properties(Readme.InterruptedParallelCampaignsRecoverToOneRunsBytes PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900
                     ENVIRONMENT STARCAL_FSYNC_DELAY_US=50000)
add_test(NAME Readme.SlurmRecipeMergesToOneRun
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/slurm_recipe.sh $<TARGET_FILE:starcal> ${CMAKE_SOURCE_DIR}/README.md)
set_tests_properties(Readme.SlurmRecipeMergesToOneRun PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)

# The manual: its length, its words, and every figure it quotes found in docs/results.md.
add_test(NAME Docs.ReadmeIsAManualWhoseFiguresAreMeasured COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/docs/manual.sh ${CMAKE_SOURCE_DIR})

# One answer whatever the door: every command that detects, identifies or calibrates, on the real frames.
starcal_test(door_tests cli/test_doors.cpp)
target_compile_definitions(door_tests PRIVATE STARCAL_BINARY="$<TARGET_FILE:starcal>"
                           STARCAL_REAL_FRAMES_DEFAULT="${STARCAL_REAL_FRAMES_DIR}")
add_dependencies(door_tests starcal)

# SIGINT/SIGTERM at any moment after the dynamic loader: exit 130. The preloaded module raises
# SIGTERM from a library initialiser, before main().
add_library(sigterm_while_libraries_initialise MODULE cli/sigterm_while_libraries_initialise.cpp)
starcal_test(interrupt_tests cli/test_interrupts.cpp)
target_compile_definitions(interrupt_tests PRIVATE STARCAL_BINARY="$<TARGET_FILE:starcal>"
                           STARCAL_SIGTERM_WHILE_LIBRARIES_INITIALISE="$<TARGET_FILE:sigterm_while_libraries_initialise>")
add_dependencies(interrupt_tests starcal sigterm_while_libraries_initialise)

# Never delete a user's file, never a wrong answer called good, never hang, never mix runs.
starcal_test(reliability_tests cli/test_reliability.cpp)
target_compile_definitions(reliability_tests PRIVATE STARCAL_BINARY="$<TARGET_FILE:starcal>")
add_dependencies(reliability_tests starcal)
# The same on file systems a test mounts (a full tmpfs, a bind mount), in a mount namespace of its
# own: skipped, with the reason, where namespaces or mounts are not allowed.
foreach(case IN ITEMS ADiskFullDuringARunStopsItWithOneLineAndResumeFinishesIt
                      APatternCacheOnAFullDiskIsToldOnceAndTheRunCompletes
                      ForceIntoABindMountOfTheImageFolderIsRefusedAndRemovesNothing)
  add_test(NAME Reliability.${case} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/mounted_folders.sh $<TARGET_FILE:starcal> ${case})
  set_tests_properties(Reliability.${case} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endforeach()
