add_library(starcal_core
  src/attitude.cpp
  src/camera.cpp
  src/catalog.cpp
  src/files.cpp
  src/image_io.cpp
  src/json_io.cpp
  src/sensor.cpp
  src/wcs.cpp)
target_include_directories(starcal_core PUBLIC include)
target_compile_definitions(starcal_core PRIVATE STARCAL_ASSET_DIR="${STARCAL_ASSET_DIR}")
target_link_libraries(starcal_core PUBLIC Eigen3::Eigen opencv_core nlohmann_json::nlohmann_json
                      PRIVATE PkgConfig::OIIO)
