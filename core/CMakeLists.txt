# Image formats other than PNG, JPEG and TIFF, through OpenImageIO, in a plugin that core opens on
# first use (src/image_plugin.hpp says why). It sits beside build/starcal.
add_library(starcal_image_io MODULE plugin/oiio_formats.cpp)
target_link_libraries(starcal_image_io PRIVATE PkgConfig::OIIO)
set_target_properties(starcal_image_io PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}"
                      CXX_VISIBILITY_PRESET hidden)

add_library(starcal_core
  src/attitude.cpp
  src/typed_values.cpp
  src/sensor_json.cpp
  src/cache_folder.cpp
  src/camera.cpp
  src/deep_catalog.cpp
  src/image_date.cpp
  src/catalog.cpp
  src/files.cpp
  src/image_io.cpp
  src/fits_header.cpp
  src/names.cpp
  src/jpeg_codec.cpp
  src/json_io.cpp
  src/png_codec.cpp
  src/sensor.cpp
  src/sky.cpp
  src/stellarium_stars.cpp
  src/star_id.cpp
  src/tiff_codec.cpp
  src/wcs.cpp)
target_include_directories(starcal_core PUBLIC include)
target_compile_definitions(starcal_core PRIVATE STARCAL_ASSET_DIR="${STARCAL_ASSET_DIR}"
                           STARCAL_IMAGE_PLUGIN_NAME="$<TARGET_FILE_NAME:starcal_image_io>"
                           STARCAL_IMAGE_PLUGIN_BUILT="$<TARGET_FILE:starcal_image_io>")
# PNG, JPEG and TIFF are read in core, by the libraries OpenImageIO itself decodes them with.
find_package(JPEG REQUIRED)
find_package(TIFF REQUIRED)
# Apparent and observed places (sky.cpp): ERFA, Debian's liberfa-dev.
pkg_check_modules(ERFA REQUIRED IMPORTED_TARGET erfa)
target_link_libraries(starcal_core PUBLIC Eigen3::Eigen opencv_core nlohmann_json::nlohmann_json
                      PRIVATE PNG::PNG JPEG::JPEG TIFF::TIFF PkgConfig::ERFA ${CMAKE_DL_LIBS})
# Whatever links core can read every format: the plugin is built with it.
add_dependencies(starcal_core starcal_image_io)
