add_library(starcal_identify src/pattern_db.cpp src/pattern_storage.cpp src/field_databases.cpp src/identify.cpp src/pattern_search.cpp src/multiscale.cpp src/tracking.cpp src/verify.cpp src/identify_eval.cpp)
target_include_directories(starcal_identify PUBLIC include)
target_link_libraries(starcal_identify PUBLIC starcal_core)
