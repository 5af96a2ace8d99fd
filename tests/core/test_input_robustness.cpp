// Bad input is refused with one line naming the file and the rule it breaks, and never waited on:
// a truncated image is not read with its missing part as blank, a FIFO or a device is not
// opened, and integer fields are read as integers, not through a double that rounds them.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <future>
#include <limits>
#include <random>
#include <string>

#include "starcal/catalog.hpp"
#include "scratch_folder.hpp"
#include "starcal/error.hpp"
#include "starcal/identify.hpp"
#include "starcal/image_io.hpp"
#include "starcal/json_io.hpp"

namespace starcal {
namespace {

namespace fs = std::filesystem;

std::string scratchPath(const std::string& name) {
  static const testing_support::ScratchFolder folder("starcal_input_robustness");
  return (folder.path() / name).string();
}

// The InputError message `call` throws; "" when it throws none.
std::string inputErrorOf(const std::function<void()>& call) {
  try {
    call();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// ---------------------------------------------------------------- truncated images

// A copy of `whole` cut to `bytes`.
std::string truncatedCopy(const std::string& whole, std::uintmax_t bytes, const std::string& name) {
  const std::string path = scratchPath(name);
  fs::copy_file(whole, path, fs::copy_options::overwrite_existing);
  fs::permissions(path, fs::perms::owner_read | fs::perms::owner_write, fs::perm_options::add);  // the shared frames are read-only
  fs::resize_file(path, bytes);
  return path;
}

void expectRefusedAsTruncated(const std::string& path) {
  const std::string error = inputErrorOf([&] { loadImage(path); });
  EXPECT_EQ(error.rfind(path + ": truncated or corrupt image", 0), 0u) << "got: '" << error << "'";
}

// The cuts that matter: half the file, most of it, and all but the JPEG end-of-image marker.
std::vector<std::uintmax_t> cutsOf(std::uintmax_t size) { return {size / 2, size * 9 / 10, size - 2}; }

// libjpeg only warns at a JPEG that ends early and fills the rest of the frame with grey;
// read as it was, such a frame led to a misleading "no pattern matched" instead of exit 3.
TEST(TruncatedImages, AJpegCutAnywhereIsRefusedWithTheFileNamedAndTheWholeFileStillLoads) {
  const fs::path frame = fs::path(STARCAL_REAL_FRAMES_DEFAULT) / "cedar_crappy.jpg";
  if (!fs::is_regular_file(frame)) GTEST_SKIP() << "no real frames at " << STARCAL_REAL_FRAMES_DEFAULT;
  const std::string whole = truncatedCopy(frame.string(), fs::file_size(frame), "whole.jpg");
  EXPECT_EQ(loadImage(whole).image.width, 507);
  int cut_number = 0;
  for (const std::uintmax_t bytes : cutsOf(fs::file_size(frame))) {
    expectRefusedAsTruncated(truncatedCopy(frame.string(), bytes, "cut_" + std::to_string(cut_number++) + ".jpg"));
  }
}

// The check must hold for every valid file: each real camera's JPEG frame still loads.
TEST(TruncatedImages, EveryWholeRealJpegFrameStillLoads) {
  const fs::path dir = STARCAL_REAL_FRAMES_DEFAULT;
  if (!fs::is_directory(dir)) GTEST_SKIP() << "no real frames at " << dir;
  int checked = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".jpg") continue;
    const std::string error = inputErrorOf([&] { loadImage(entry.path().string()); });
    EXPECT_EQ(error, "") << entry.path();
    ++checked;
  }
  EXPECT_GT(checked, 0);
}

// libtiff leaves the strips that a short TIFF lacks black, and read_image still succeeds.
TEST(TruncatedImages, ATiffCutShortIsRefusedWithTheFileNamedAndTheWholeFileStillLoads) {
  constexpr int kWidth = 256, kHeight = 192;
  std::vector<std::uint16_t> counts(static_cast<std::size_t>(kWidth) * kHeight);
  std::mt19937 rng(11);
  for (auto& count : counts) count = static_cast<std::uint16_t>(rng());
  const std::string whole = scratchPath("frame.tif");
  writeImage16(whole, kWidth, kHeight, counts);
  EXPECT_EQ(loadImage(whole).counts.pixels, counts);
  const std::uintmax_t size = fs::file_size(whole);
  expectRefusedAsTruncated(truncatedCopy(whole, size / 2, "half.tif"));
  expectRefusedAsTruncated(truncatedCopy(whole, size * 9 / 10, "most.tif"));
}

// A FITS file's header is checked before its reader is given it: the reader trusts the header's
// numbers (a header shifted by one byte made it ask for 8 GB, found by fuzzing).
std::string copyWithBytes(const std::string& whole, const std::string& name, const std::function<void(std::string&)>& change) {
  std::ifstream in(whole, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  change(bytes);
  const std::string path = scratchPath(name);
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

TEST(DamagedFits, AHeaderThatIsShiftedNotAsciiOrPromisesMorePixelsThanTheFileHoldsIsRefusedNamingTheFile) {
  constexpr int kWidth = 64, kHeight = 48;
  std::vector<std::uint16_t> counts(static_cast<std::size_t>(kWidth) * kHeight, 1000);
  const std::string whole = scratchPath("frame.fits");
  writeImage16(whole, kWidth, kHeight, counts);
  EXPECT_EQ(loadImage(whole).image.width, kWidth);
  const auto error_of = [](const std::string& path) { return inputErrorOf([&] { loadImage(path); }); };
  const std::string shifted = copyWithBytes(whole, "shifted.fits", [](std::string& b) { b.insert(b.begin(), '\x02'); });
  EXPECT_EQ(error_of(shifted), shifted + ": not a FITS file: it does not begin with the card 'SIMPLE  ='");
  const std::string binary = copyWithBytes(whole, "binary.fits", [](std::string& b) { b[170] = '\x01'; });
  EXPECT_EQ(error_of(binary), binary + ": damaged FITS header: card 3 holds bytes that are not printable ASCII");
  const std::string cut = truncatedCopy(whole, 2880 + 100, "cut.fits");
  EXPECT_EQ(error_of(cut).rfind(cut + ": truncated FITS file: its header gives", 0), 0u) << error_of(cut);
  const std::string no_end = copyWithBytes(whole, "no-end.fits", [](std::string& b) {
    for (std::size_t at = 0; at + 80 <= 2880; at += 80) {
      if (b.compare(at, 4, "END ") == 0) b[at] = 'X';
    }
  });
  EXPECT_NE(error_of(no_end).find("damaged FITS header"), std::string::npos) << error_of(no_end);
}

// ---------------------------------------------------------------- files that are not regular

// Long enough for any machine to finish a call that does not wait (building a pattern database
// takes well under a second), short enough that a regression fails instead of hanging the run.
constexpr auto kPatience = std::chrono::seconds(30);

struct Finished {
  bool in_time = false;
  std::string input_error;  // what the call threw as InputError, "" when nothing
};

// Runs `call` on a thread of its own and waits at most kPatience. A call that is stuck on the
// FIFO is then let go, by opening the FIFO for writing and closing it again (a blocked reader
// sees the end of the file), so that the thread ends and the test reports the failure.
Finished finishesWithoutWaitingOn(const std::string& fifo, const std::function<void()>& call) {
  auto outcome = std::async(std::launch::async, [&] { return inputErrorOf(call); });
  if (outcome.wait_for(kPatience) == std::future_status::ready) return {true, outcome.get()};
  while (outcome.wait_for(std::chrono::milliseconds(100)) != std::future_status::ready) {
    const int writer = ::open(fifo.c_str(), O_WRONLY | O_NONBLOCK);
    if (writer >= 0) ::close(writer);
  }
  return {false, outcome.get()};
}

std::string fifoAt(const std::string& path) {
  std::error_code ignored;
  fs::remove(path, ignored);
  EXPECT_EQ(::mkfifo(path.c_str(), 0600), 0) << path;
  return path;
}

TEST(NonRegularFiles, AFifoNamedAsAnImageIsRefusedAtOnceWithItsKind) {
  const std::string fifo = fifoAt(scratchPath("x.png"));
  const Finished finished = finishesWithoutWaitingOn(fifo, [&] { loadImage(fifo); });
  EXPECT_TRUE(finished.in_time) << "loadImage waited on a FIFO";
  EXPECT_EQ(finished.input_error, fifo + ": not a regular file (a FIFO)");
}

TEST(NonRegularFiles, ADeviceNamedAsAnImageIsRefusedWithItsKind) {
  EXPECT_EQ(inputErrorOf([] { loadImage("/dev/null"); }), "/dev/null: not a regular file (a character device)");
}

TEST(NonRegularFiles, AJsonFileThatIsAFifoIsRefusedNotWaitedOn) {
  const std::string fifo = fifoAt(scratchPath("sensor.json"));
  const Finished finished = finishesWithoutWaitingOn(fifo, [&] { readJsonFile(fifo); });
  EXPECT_TRUE(finished.in_time) << "readJsonFile waited on a FIFO";
  EXPECT_EQ(finished.input_error, fifo + ": not a regular file (a FIFO)");
}

// `identify photo.jpg` instead of `identify photo.spots.json`: the message says what was given.
TEST(JsonFiles, AnImageGivenWhereJsonIsWantedIsNamedAsAnImage) {
  const std::string jpeg = assetPath("real-frames/cedar_orion2.jpg");
  EXPECT_EQ(inputErrorOf([&] { readJsonFile(jpeg); }), jpeg + ": is an image, not a JSON file (detect it first: starcal detect)");
}

TEST(NonRegularFiles, AStarCatalogThatIsAFifoIsRefusedNotWaitedOn) {
  const std::string fifo = fifoAt(scratchPath("catalog.csv"));
  const Finished finished = finishesWithoutWaitingOn(fifo, [&] { StarCatalog::load(fifo); });
  EXPECT_TRUE(finished.in_time) << "StarCatalog::load waited on a FIFO";
  EXPECT_EQ(finished.input_error, fifo + ": not a regular file (a FIFO)");
}

// The cache is starcal's own file, not the user's: whatever sits at its path is rebuilt over,
// like a damaged cache, and never waited on.
TEST(NonRegularFiles, APatternCacheThatIsAFifoIsRebuiltNotWaitedOn) {
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  const PatternDatabaseOptions options = patternOptionsFor(loadSensor(assetPath("sensors/he2016.json")).nominal, catalog);
  const std::string cache_dir = scratchPath("cache");
  fs::create_directories(cache_dir);
  const std::string fifo = fifoAt(cache_dir + "/" + PatternDatabase::cacheFileName(catalog, options));
  bool loaded = true;
  std::size_t patterns = 0;
  const Finished finished = finishesWithoutWaitingOn(fifo, [&] {
    patterns = cachedPatternDatabase(catalog, options, cache_dir, &loaded).size();
  });
  ASSERT_TRUE(finished.in_time) << "the pattern database waited on a FIFO at its cache path";
  EXPECT_EQ(finished.input_error, "");
  EXPECT_FALSE(loaded);
  EXPECT_GT(patterns, 0u);
  EXPECT_TRUE(fs::is_regular_file(fifo)) << "the rebuilt database was not stored in the FIFO's place";
}

// ---------------------------------------------------------------- integer fields

Json he2016With(const std::string& pointer, const std::string& value_as_written) {
  Json sensor = readJsonFile(assetPath("sensors/he2016.json"));
  sensor[Json::json_pointer(pointer)] = Json::parse(value_as_written);  // parsed as a file would be
  return sensor;
}

std::string sensorErrorOf(const Json& sensor) {
  return inputErrorOf([&] { sensorFromJson(sensor, "sensor.json"); });
}

// Read through a double, seeds above 2^53 were rounded and 2^64 - 1 became 0.
TEST(IntegerFields, AHotPixelSeedIsKeptExactlyUpToTwoToTheSixtyFourMinusOne) {
  for (const std::uint64_t seed : {std::uint64_t{0}, (std::uint64_t{1} << 53) + 1, std::numeric_limits<std::uint64_t>::max()}) {
    const Sensor sensor = sensorFromJson(he2016With("/detector/hot_pixel_seed", std::to_string(seed)), "sensor.json");
    EXPECT_EQ(sensor.detector.hot_pixel_seed, seed);
    EXPECT_EQ(sensorFromJson(toJson(sensor), "again.json").detector.hot_pixel_seed, seed);
  }
}

// 2^64 and 1e308 are parsed as doubles, which no seed is exactly; 1.5 and -1 are no seeds at all.
TEST(IntegerFields, AHotPixelSeedThatIsNotAnExactWholeNumberIsRefusedWithTheRuleNamed) {
  for (const char* seed : {"18446744073709551616", "1e308", "1.5", "-1"}) {
    EXPECT_EQ(sensorErrorOf(he2016With("/detector/hot_pixel_seed", seed)),
              "sensor.json: field 'detector.hot_pixel_seed' must be a whole number from 0 to 18446744073709551615")
        << seed;
  }
}

TEST(IntegerFields, AFrameTruthSeedIsReadExactlyAsWell) {
  const Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
  FrameTruth truth;
  truth.image = "frame.png";
  truth.true_camera = sensor.truth;
  truth.nominal_camera = sensor.nominal;
  truth.seed = std::numeric_limits<std::uint64_t>::max();
  EXPECT_EQ(truthFromJson(toJson(truth), "frame.truth.json").seed, truth.seed);
  Json rounded = toJson(truth);
  rounded["seed"] = 1.8446744073709552e19;
  EXPECT_NE(inputErrorOf([&] { truthFromJson(rounded, "frame.truth.json"); }).find("'seed' must be a whole number from 0 to"),
            std::string::npos);
}

TEST(IntegerFields, AnIntegerFieldOutsideIntsRangeIsRefusedWithTheRangeNamed) {
  for (const char* width : {"1e12", "4294967296", "-2147483649", "1.5", "\"1024\""}) {
    EXPECT_EQ(sensorErrorOf(he2016With("/nominal_camera/width_px", width)),
              "sensor.json: field 'nominal_camera.width_px' must be an integer from -2147483648 to 2147483647")
        << width;
  }
  // A whole number written as a float is still that number.
  EXPECT_EQ(sensorFromJson(he2016With("/detector/adc_bits", "12.0"), "sensor.json").detector.adc_bits, 12);
}

// focal_mm = 100001 used to be told it "must be positive".
TEST(IntegerFields, ARangeCheckNamesTheBoundThatIsBroken) {
  EXPECT_EQ(sensorErrorOf(he2016With("/nominal_camera/focal_mm", "100001")),
            "sensor.json: field 'nominal_camera.focal_mm' must be at most 100000 (mm)");
  EXPECT_EQ(sensorErrorOf(he2016With("/nominal_camera/focal_mm", "0")),
            "sensor.json: field 'nominal_camera.focal_mm' must be positive (mm)");
}

// ---------------------------------------------------------------- sensor files

// he2016's detector corner lies r = 10.86 mm from the centre (1024 px of 0.015 mm).
TEST(SensorFiles, ADistortionTermThatMovesTheCornerByItsWholeRadiusOrMoreIsNamed) {
  // q1 1e308 was blamed on focal_mm (a field of 180 degrees); q2 1e300 rendered frames of no star.
  EXPECT_EQ(sensorErrorOf(he2016With("/nominal_camera/q1", "1e308")).rfind(
                "sensor.json: field 'nominal_camera.q1' distorts the detector's corner by 100 % or more: "
                "|q1 r^2 + q2 r^4 + q3 r^6| at its r = 10.86 mm must be below 1", 0),
            0u);
  EXPECT_NE(sensorErrorOf(he2016With("/true_camera/q2", "1e300")).find("field 'true_camera.q2' distorts the detector's corner"),
            std::string::npos);
  EXPECT_NE(sensorErrorOf(he2016With("/true_camera/q3", "1e-3")).find("field 'true_camera.q3' distorts the detector's corner"),
            std::string::npos);
  // Below 100 % at the corner the camera is taken, however strong.
  const double r2 = std::pow(std::hypot(512 * 0.015 + 0.15, 512 * 0.015 + 0.15), 2);
  EXPECT_EQ(sensorErrorOf(he2016With("/true_camera/q1", std::to_string(0.9 / r2))), "");
  EXPECT_NE(sensorErrorOf(he2016With("/true_camera/q1", std::to_string(1.01 / r2))).find("'true_camera.q1' distorts"),
            std::string::npos);
}

TEST(SensorFiles, AnUnknownFieldIsRefusedNamingTheNearestKnownOne) {
  EXPECT_EQ(sensorErrorOf(he2016With("/true_camera/q_1", "5e-4")),
            "sensor.json: field 'true_camera.q_1' is not a sensor file field (did you mean q1?)");
  EXPECT_EQ(sensorErrorOf(he2016With("/magnitude_limt", "5")),
            "sensor.json: field 'magnitude_limt' is not a sensor file field (did you mean magnitude_limit?)");
  EXPECT_EQ(sensorErrorOf(he2016With("/detector/colour", "1")),
            "sensor.json: field 'detector.colour' is not a sensor file field (the known ones here are psf_sigma_px, "
            "dark_current_e_per_px_s, read_noise_e, gain_e_per_adu, bias_adu, full_well_e, adc_bits, hot_pixel_fraction, "
            "hot_pixel_dark_e_per_s, hot_pixel_seed)");
  // A camera written by starcal may say its pitch is assumed; a description is for people.
  EXPECT_EQ(sensorErrorOf(he2016With("/nominal_camera/pitch_known", "true")), "");
  EXPECT_EQ(sensorErrorOf(he2016With("/description", "\"a note\"")), "");
}

TEST(SensorFiles, StarcalsOwnCopyOfASensorIsReadAsWritten) {
  const Sensor sensor = sensorFromOwnJson(he2016With("/true_camera/from_a_later_starcal", "1"), "run.json");
  EXPECT_EQ(sensor.name, "he2016");
}

TEST(SensorFiles, EveryBundledSensorFileLoads) {
  int files = 0;
  for (const auto& entry : fs::directory_iterator(assetPath("sensors"))) {
    if (entry.path().extension() != ".json") continue;
    EXPECT_EQ(inputErrorOf([&] { loadSensor(entry.path().string()); }), "") << entry.path();
    ++files;
  }
  EXPECT_GE(files, 6);
}

}  // namespace
}  // namespace starcal
