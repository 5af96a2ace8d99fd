add_library(starcal_calibrate src/calibrate.cpp src/export.cpp)
target_include_directories(starcal_calibrate PUBLIC include)
target_link_libraries(starcal_calibrate PUBLIC starcal_core)
