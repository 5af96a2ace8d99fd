add_library(starcal_render src/render.cpp src/clutter.cpp src/motion.cpp)
target_include_directories(starcal_render PUBLIC include)
target_link_libraries(starcal_render PUBLIC starcal_core)
