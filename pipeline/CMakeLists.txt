add_library(starcal_pipeline src/frames.cpp src/calibrations.cpp src/run.cpp src/merge.cpp src/run_folder.cpp src/experiment.cpp src/decentering.cpp src/ground_test.cpp src/ground_experiment.cpp src/jobs.cpp src/real_frames.cpp src/frame_table.cpp src/field_search.cpp src/camera_choice.cpp src/requests.cpp src/run_record.cpp)
target_include_directories(starcal_pipeline PUBLIC include)
target_link_libraries(starcal_pipeline PUBLIC starcal_core starcal_render starcal_detect starcal_identify starcal_calibrate
                      Threads::Threads)
