#include <opencv2/core/persistence.hpp>

#include "starcal/calibrate.hpp"
#include "starcal/error.hpp"
#include "starcal/files.hpp"

namespace starcal {

void writeOpenCvYaml(const std::string& path, const CameraModel& camera) {
  const OpenCvCamera cv_camera = toOpenCv(camera);
  writeAtomicallyWith(path, [&](const std::string& temporary) {
    cv::FileStorage storage(temporary, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
    if (!storage.isOpened()) throw InputError(path + ": cannot create file");
    storage << "image_width" << camera.width_px;
    storage << "image_height" << camera.height_px;
    storage << "camera_matrix" << cv::Mat(cv_camera.camera_matrix);
    storage << "distortion_coefficients" << cv_camera.distortion;
    storage << "pixel_pitch_mm" << camera.pitch_mm;
    storage << "note" << "OpenCV frame = starcal camera frame rotated 180 deg about the boresight";
    storage.release();
  });
}

}  // namespace starcal
