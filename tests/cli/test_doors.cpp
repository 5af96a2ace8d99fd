// One answer whatever the door: every real frame ($STARCAL_REAL_FRAMES, else ../shared/real-frames,
// else the shipped assets/real-frames), with the camera given each way a user can give it, through every command
// that detects and identifies (detect + identify, run --from-images, eval-real), gives the same
// spots and the same identification, and `calibrate FRAME.id.json` the calibration `run` gives.
// Provenance fields (file names, times) aside, the files are compared value for value, exactly.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <algorithm>
#include <fstream>
#include <map>

#include "starcal/files.hpp"
#include "starcal/json_io.hpp"
#include "starcal/sensor.hpp"
#include "starcal_process.hpp"

namespace starcal {
namespace {

namespace fs = std::filesystem;

std::string realFramesDir() {
  if (const char* dir = std::getenv("STARCAL_REAL_FRAMES")) return dir;
  return STARCAL_REAL_FRAMES_DEFAULT;
}

Outcome starcalWithCache(const std::string& arguments, const std::string& cache_dir) {
  return starcal(arguments, "STARCAL_CACHE_DIR=" + cache_dir + " ");
}

std::string exact(double value) {
  char text[40];
  std::snprintf(text, sizeof text, "%.17g", value);
  return text;
}

// A sidecar without what only says where and when it was made.
// Names, times and how the camera was told aside. Whether a pitch was given is how the camera
// reached starcal (--fov-deg gives none, --focal-mm --pitch-mm one), not what was found: it
// changes the units results are printed in, never a value.
Json withoutProvenance(const std::string& path) {
  Json json = readJsonFile(path);
  for (const char* key : {"image", "spots_file", "time_ms"}) json.erase(key);
  for (const char* camera : {"nominal_camera", "camera_estimate", "camera"}) {
    if (json.contains(camera)) json[camera].erase("pitch_known");
  }
  return json;
}

struct Frame {
  std::string stem, image;
  int width = 0, height = 0;
  bool reference_solved = false;
  double guess_px = 0.0;  // the focal-length guess eval-real makes (the reference's, 3 % off)
};

// The frames eval-real takes, with its guess of each one's focal length.
std::vector<Frame> framesWithGuesses(const std::string& dir) {
  std::vector<Frame> frames;
  std::map<std::pair<int, int>, double> solved_focal;  // a negative frame borrows its camera's focal
  std::vector<std::string> references;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name.ends_with(".reference.json")) references.push_back(name);
  }
  std::sort(references.begin(), references.end());  // the first solved frame of a size, as eval-real takes it
  for (const std::string& name : references) {
    const Json ref = readJsonFile(dir + "/" + name);
    Frame frame{name.substr(0, name.size() - 15), ref.at("image").get<std::string>(), ref.at("width_px").get<int>(),
                ref.at("height_px").get<int>(), ref.value("solved", false), 0.0};
    if (frame.reference_solved) {
      frame.guess_px = ref.at("focal_px").get<double>();
      solved_focal.try_emplace({frame.width, frame.height}, frame.guess_px);
    }
    frames.push_back(frame);
  }
  for (auto& frame : frames) {
    if (!frame.reference_solved) frame.guess_px = solved_focal.count({frame.width, frame.height}) ? solved_focal[{frame.width, frame.height}] : 0.0;
    frame.guess_px *= 1.03;
  }
  return frames;
}

class Doors : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("starcal_doors_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::string cache() const { return path("cache"); }

  // detect + identify into door/, with the camera flags of each step.
  void detectAndIdentify(const std::string& door, const std::string& image, const std::string& stem,
                         const std::string& detect_camera, const std::string& identify_camera) {
    const Outcome detect = starcalWithCache("detect " + image + " --quiet --out " + path(door) + " " + detect_camera, cache());
    ASSERT_EQ(detect.exit_code, 0) << detect.output;
    const Outcome identify = starcalWithCache("identify " + path(door + "/" + stem + ".spots.json") + " --quiet --out " + path(door) + " " +
                                         identify_camera,
                                     cache());
    ASSERT_EQ(identify.exit_code, 0) << identify.output;
  }
  // run --from-images on a folder holding this image alone.
  void runFromImages(const std::string& door, const std::string& image, const std::string& camera) {
    const std::string images = path(door + "-images");
    fs::create_directories(images);
    fs::create_symlink(image, fs::path(images) / fs::path(image).filename());
    const Outcome run = starcalWithCache("run --quiet --from-images " + images + " --out " + path(door) + " " + camera, cache());
    // Exit 4 when the frame is not identified (the negative frame): its files are still written.
    ASSERT_TRUE(run.exit_code == 0 || run.exit_code == 4) << run.output;
  }
  std::string sensorFile(const std::string& name, const Frame& frame, double focal_mm) const {
    const Json sensor = {{"name", name},
                         {"nominal_camera",
                          {{"focal_mm", focal_mm}, {"pitch_mm", kAssumedPitchMm}, {"width_px", frame.width}, {"height_px", frame.height}}}};
    std::ofstream(path(name + ".json")) << sensor.dump();
    return path(name + ".json");
  }
  fs::path dir_;
};

void expectSame(const std::string& what, const std::string& a, const std::string& b) {
  ASSERT_TRUE(fs::exists(a)) << a;
  ASSERT_TRUE(fs::exists(b)) << b;
  EXPECT_EQ(withoutProvenance(a), withoutProvenance(b)) << what << ": " << a << " differs from " << b;
}

TEST_F(Doors, EveryDoorGivesTheSameSpotsIdentificationAndCalibration) {
  const std::string real = realFramesDir();
  if (!fs::exists(real + "/INDEX.md")) GTEST_SKIP() << "no real frames at " << real << " (set STARCAL_REAL_FRAMES to run)";
  const Outcome eval = starcalWithCache("eval-real " + real + " --cache-dir " + cache() + " --sidecars " + path("eval") + " --out " +
                                   path("eval.json"),
                               cache());
  ASSERT_EQ(eval.exit_code, 0) << eval.output;
  const Json evaluation = readJsonFile(path("eval.json"));
  EXPECT_EQ(evaluation["totals"]["frames_wrong"], 0) << eval.output;
  EXPECT_EQ(evaluation["totals"]["identified"], evaluation["totals"]["solvable"]) << eval.output;
  EXPECT_EQ(evaluation["totals"]["negatives_refused"], evaluation["totals"]["negatives"]) << eval.output;

  int frames = 0, solved_everywhere = 0;
  for (const Frame& frame : framesWithGuesses(real)) {
    if (!(frame.guess_px > 0.0)) continue;
    SCOPED_TRACE(frame.stem);
    ++frames;
    const std::string image = real + "/" + frame.image;
    // Camera A: eval-real's guess as a focal length, and as a sensor file holding only it.
    const double focal_a = frame.guess_px * kAssumedPitchMm;
    const std::string flags_a = "--focal-mm " + exact(focal_a) + " --pitch-mm " + exact(kAssumedPitchMm);
    const std::string sensor_a = "--sensor " + sensorFile(frame.stem + "-a", frame, focal_a);
    // Camera B: a field of view, and the focal length starcal makes of it, both ways.
    const double fov_deg = 2.0 * std::atan(0.5 * frame.width / frame.guess_px) * 180.0 / 3.14159265358979323846;
    const double focal_b = sensorFromFieldOfView(frame.width, frame.height, fov_deg, "test").nominal.focal_mm;
    const std::string fov_b = "--fov-deg " + exact(fov_deg);
    const std::string flags_b = "--focal-mm " + exact(focal_b) + " --pitch-mm " + exact(kAssumedPitchMm);

    detectAndIdentify(frame.stem + "-nocamera", image, frame.stem, "", flags_a);
    detectAndIdentify(frame.stem + "-focal", image, frame.stem, flags_a, flags_a);
    detectAndIdentify(frame.stem + "-sensor", image, frame.stem, sensor_a, sensor_a);
    detectAndIdentify(frame.stem + "-fov", image, frame.stem, fov_b, fov_b);
    detectAndIdentify(frame.stem + "-focal-b", image, frame.stem, flags_b, flags_b);
    runFromImages(frame.stem + "-run-focal", image, flags_a);
    runFromImages(frame.stem + "-run-sensor", image, sensor_a);
    runFromImages(frame.stem + "-run-fov", image, fov_b);

    const auto spots = [&](const std::string& door) { return path(door + "/" + frame.stem + ".spots.json"); };
    const auto id = [&](const std::string& door) { return path(door + "/" + frame.stem + ".id.json"); };
    const std::string reference_spots = spots(frame.stem + "-nocamera");
    for (const char* door : {"-focal", "-sensor", "-fov", "-focal-b", "-run-focal", "-run-sensor", "-run-fov"}) {
      expectSame("spots", reference_spots, spots(frame.stem + door));
    }
    expectSame("spots", reference_spots, spots("eval"));
    const std::string reference_id = id(frame.stem + "-focal");
    for (const char* door : {"-nocamera", "-sensor", "-run-focal", "-run-sensor"}) expectSame("identification", reference_id, id(frame.stem + door));
    expectSame("identification", reference_id, id("eval"));
    expectSame("identification (field of view)", id(frame.stem + "-focal-b"), id(frame.stem + "-fov"));
    expectSame("identification (field of view)", id(frame.stem + "-focal-b"), id(frame.stem + "-run-fov"));

    const Json identification = readJsonFile(reference_id);
    if (identification.at("status") != "solved") {
      EXPECT_FALSE(frame.reference_solved) << "a frame the reference solved was not identified";
      continue;
    }
    ++solved_everywhere;
    // The same WCS from every door that writes one: run, identify and eval-real --sidecars, byte for byte.
    const std::string run_wcs = path(frame.stem + "-run-focal/" + frame.stem + ".wcs");
    ASSERT_TRUE(fs::exists(run_wcs)) << run_wcs;
    EXPECT_EQ(readTextFile(path("eval/" + frame.stem + ".wcs")), readTextFile(run_wcs)) << "eval-real --sidecars: " << frame.stem;
    EXPECT_EQ(readTextFile(path(frame.stem + "-focal/" + frame.stem + ".wcs")), readTextFile(run_wcs)) << "identify: " << frame.stem;
    // calibrate FRAME.id.json: the calibration run gave for the same frame.
    const Outcome calibrate = starcalWithCache("calibrate " + reference_id + " --out " + path(frame.stem + "-calibration.json"), cache());
    const std::string run_calibration = path(frame.stem + "-run-focal/calibration_joint_all.json");
    if (!fs::exists(run_calibration)) {
      EXPECT_NE(calibrate.exit_code, 0) << "run could not calibrate the frame, calibrate did: " << calibrate.output;
      continue;
    }
    ASSERT_EQ(calibrate.exit_code, 0) << calibrate.output;
    const Json ours = readJsonFile(path(frame.stem + "-calibration.json")), runs = readJsonFile(run_calibration);
    EXPECT_EQ(ours["parameter_order"], runs["parameter_order"]);
    EXPECT_EQ(ours["quality"]["held"], runs["quality"]["held"]);
    EXPECT_EQ(ours["note"], runs["note"]);
    const double f_ours = ours["camera"]["focal_mm"].get<double>(), f_run = runs["camera"]["focal_mm"].get<double>();
    EXPECT_LE(std::abs(f_ours - f_run), 1e-9 * f_run) << f_ours << " vs " << f_run;
  }
  EXPECT_GE(frames, 11);  // 11 shipped frames, 18 in the full set
  EXPECT_EQ(solved_everywhere, evaluation["totals"]["solvable"].get<int>());
}

// A date moves the bundled catalog's stars by their proper motions, and every door moves them
// alike: run --from-images --epoch and detect + identify --epoch + calibrate give the same
// identification and calibration, and not the J2000.0 one.
TEST_F(Doors, AnEpochMovesTheStarsAlikeThroughEveryDoor) {
  const std::string real = realFramesDir();
  if (!fs::exists(real + "/INDEX.md")) GTEST_SKIP() << "no real frames at " << real << " (set STARCAL_REAL_FRAMES to run)";
  const auto frames = framesWithGuesses(real);
  const auto solved = std::find_if(frames.begin(), frames.end(), [](const Frame& f) { return f.reference_solved; });
  ASSERT_NE(solved, frames.end());
  const Frame& frame = *solved;
  const std::string image = real + "/" + frame.image;
  const std::string camera = "--focal-mm " + exact(frame.guess_px * kAssumedPitchMm) + " --pitch-mm " + exact(kAssumedPitchMm);
  runFromImages("run-2026", image, camera + " --epoch 2026.5");
  runFromImages("run-2000", image, camera);
  detectAndIdentify("cli-2026", image, frame.stem, camera, camera + " --epoch 2026.5");
  const std::string id = path("cli-2026/" + frame.stem + ".id.json");
  expectSame("identification at 2026.5", id, path("run-2026/" + frame.stem + ".id.json"));
  const Identification moved = loadIdentification(id);
  ASSERT_TRUE(moved.solved) << moved.reason;
  EXPECT_DOUBLE_EQ(moved.epoch_year, 2026.5);
  EXPECT_NE(moved.epoch_source.find("proper motions: Hipparcos"), std::string::npos) << moved.epoch_source;
  const Outcome calibrate = starcalWithCache("calibrate " + id + " --out " + path("calibration-2026.json"), cache());
  ASSERT_EQ(calibrate.exit_code, 0) << calibrate.output;
  const Json ours = readJsonFile(path("calibration-2026.json"));
  const Json run_2026 = readJsonFile(path("run-2026/calibration_joint_all.json"));
  const Json run_2000 = readJsonFile(path("run-2000/calibration_joint_all.json"));
  const double f = ours["camera"]["focal_mm"].get<double>();
  EXPECT_LE(std::abs(f - run_2026["camera"]["focal_mm"].get<double>()), 1e-9 * f);
  EXPECT_NE(f, run_2000["camera"]["focal_mm"].get<double>()) << "the stars did not move";
}

}  // namespace
}  // namespace starcal
