// Each command's request holds its defaults and its rules: what a user is told for a value
// outside its range names the option, whichever door (CLI flag or Python keyword) it came by.
#include <gtest/gtest.h>

#include <string>

#include "starcal/camera_choice.hpp"
#include "starcal/error.hpp"
#include "starcal/requests.hpp"

namespace starcal {
namespace {

// The message validate() (or the call) refuses with, "" when it accepts.
template <typename Check>
std::string refusal(Check check) {
  try {
    check();
  } catch (const std::exception& error) {
    return error.what();
  }
  return "";
}

TEST(Requests, DefaultsAreTheLibrarysOwn) {
  const RenderRequest render;
  EXPECT_EQ(render.sensor, defaultSensorPath());
  EXPECT_EQ(render.out, "frames");
  const DetectRequest detect;
  EXPECT_EQ(detect.threshold_sigma, DetectOptions{}.threshold_sigma);
  const IdentifyRequest identify;
  EXPECT_EQ(identify.focal_tolerance, kDefaultFocalTolerance);
  const CalibrateRequest calibrate;
  EXPECT_EQ(calibrate.options.epsilon_mm, CalibrationOptions{}.epsilon_mm);
  EXPECT_EQ(calibrate.out, "calibration.json");
  const EvalIdentifyRequest eval;
  EXPECT_EQ(eval.frames, 1000);
  const ExperimentRequest experiment;
  EXPECT_EQ(experiment.name, "he2016");
}

TEST(Requests, RenderNeedsExactlyOneOfAPointingOrRandomAttitudes) {
  RenderRequest neither;
  EXPECT_NE(refusal([&] { neither.validate(); }).find("exactly one of --pointing or --random"), std::string::npos);
  RenderRequest both;
  both.pointing = Attitude{10.0, 20.0, 0.0};
  both.random = 3;
  EXPECT_NE(refusal([&] { both.validate(); }).find("exactly one"), std::string::npos);
  RenderRequest random;
  random.random = 3;
  EXPECT_EQ(refusal([&] { random.validate(); }), "");
  EXPECT_EQ(framesRequested(random), 3);
}

TEST(Requests, ValuesOutsideTheirRangesAreRefusedNamingTheOption) {
  RenderRequest render;
  render.random = 2;
  render.format = "gif";
  EXPECT_NE(refusal([&] { render.validate(); }).find("--format: 'gif'"), std::string::npos);

  DetectRequest detect;
  detect.images = {"a.png"};
  detect.threshold_sigma = 1.0;
  EXPECT_NE(refusal([&] { detect.validate(); }).find("--threshold"), std::string::npos);
  detect.threshold_sigma = 5.0;
  detect.method = "centroid";
  EXPECT_NE(refusal([&] { detect.validate(); }).find("--method"), std::string::npos);

  IdentifyRequest identify;
  identify.spot_files = {"a.spots.json"};
  identify.focal_tolerance = 2.0 * kWidestFocalTolerance;
  EXPECT_NE(refusal([&] { identify.validate(); }).find("--focal-tolerance"), std::string::npos);
  identify.focal_tolerance = kDefaultFocalTolerance;
  identify.epoch_year = 1066.0;
  EXPECT_NE(refusal([&] { identify.validate(); }).find("--epoch"), std::string::npos);

  EvalIdentifyRequest eval;
  eval.perturbation.drop_fraction = 0.95;
  EXPECT_NE(refusal([&] { eval.validate(); }).find("--drop-fraction"), std::string::npos);

  ExperimentRequest experiment;
  experiment.name = "zhang2020";
  EXPECT_NE(refusal([&] { experiment.validate(); }).find("'zhang2020' is not one of he2016"), std::string::npos);
}

TEST(Requests, CalibrationNeverHoldsTheFocalLengthNorHoldsAndFreesOneParameter) {
  CalibrateRequest request;
  request.id_files = {"a.id.json"};
  request.options.held = parameterSetFromNames({"f"});
  EXPECT_NE(refusal([&] { request.validate(); }).find("hold: f cannot be held or freed"), std::string::npos);
  request.options.held = parameterSetFromNames({"cx"});
  request.options.kept_free = parameterSetFromNames({"cx"});
  EXPECT_NE(refusal([&] { request.validate(); }).find("--hold and --free name the same parameter"), std::string::npos);
  request.options.kept_free = {};
  request.options.distortion_terms = kMostDistortionTerms + 1;
  EXPECT_NE(refusal([&] { request.validate(); }).find("distortion_terms"), std::string::npos);
}

TEST(CameraChoices, OneWayOfGivingTheCameraAtATime) {
  CameraChoice by_field_and_file;
  by_field_and_file.fov_deg = 10.0;
  by_field_and_file.sensor = "camera.json";
  EXPECT_NE(refusal([&] { by_field_and_file.validate(); }).find("--fov-deg"), std::string::npos);
  CameraChoice focal_alone;
  focal_alone.focal_mm = 50.0;
  EXPECT_NE(refusal([&] { focal_alone.validate(); }).find("--pitch-mm"), std::string::npos);
  CameraChoice too_narrow;
  too_narrow.fov_deg = 0.1;
  EXPECT_NE(refusal([&] { too_narrow.validate(); }).find("--fov-deg: 0.1 is not in [0.5, 170]"), std::string::npos);
  CameraChoice by_geometry;
  by_geometry.focal_mm = 50.0;
  by_geometry.pitch_mm = 0.005;
  EXPECT_EQ(refusal([&] { by_geometry.validate(); }), "");
  EXPECT_EQ(by_geometry.label("unused.json", SearchedField{}), "--focal-mm 50 --pitch-mm 0.005");
}

TEST(CameraChoices, TheDefaultCameraIsNeverAssumedForDataOfAnotherSize) {
  const CameraChoice none;
  const std::string refused = refusal([&] { none.resolve(640, 480, defaultSensorPath(), "frame.spots.json"); });
  EXPECT_NE(refused.find("frame.spots.json: the data are 640x480 px, not the default camera's (he2016.json"), std::string::npos);
  CameraChoice by_field;
  by_field.fov_deg = 10.0;
  const Sensor sensor = by_field.resolve(640, 480, defaultSensorPath(), "frame.spots.json");
  EXPECT_EQ(sensor.nominal.width_px, 640);
}

TEST(CameraChoices, PhotographsOfNoCameraSaidAreSearchedAndRenderingNeedsASensorFile) {
  const CameraChoice none;
  EXPECT_TRUE(none.searchesImages());
  // Searched: so the images are read, and a folder of none that read is said to be one.
  EXPECT_NE(refusal([&] { cameraOfRun(none, "photos", {"photos/a.png"}, kAutomaticCatalog); }).find("photos: holds no readable image"),
            std::string::npos);
  CameraChoice by_field;
  by_field.fov_deg = 10.0;
  EXPECT_NE(refusal([&] { cameraOfRun(by_field, "", {}, kAutomaticCatalog); }).find("rendering needs a --sensor file"), std::string::npos);
}

}  // namespace
}  // namespace starcal
