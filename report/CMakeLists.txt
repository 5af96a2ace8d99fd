add_library(starcal_report src/report.cpp src/he2016_table.cpp src/svg.cpp src/inspect.cpp src/console.cpp)
target_include_directories(starcal_report PUBLIC include)
target_link_libraries(starcal_report PUBLIC starcal_pipeline opencv_core PRIVATE opencv_imgproc)
