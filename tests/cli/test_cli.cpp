// Every class of bad input gets one clear line naming the file and the problem, and the
// documented exit code (2 usage, 3 bad input, 4 no solution); nothing crashes.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "starcal/catalog.hpp"
#include "starcal/image_io.hpp"
#include "starcal/json_io.hpp"
#include "starcal_process.hpp"
#include "../core/scratch_folder.hpp"

namespace starcal {
namespace {

namespace fs = std::filesystem;

class Cli : public testing_support::ScratchFolderTest {
 protected:
  Cli() : ScratchFolderTest("starcal_cli_") {}
  std::string write(const std::string& name, const std::string& content) const {
    std::ofstream(path(name), std::ios::binary) << content;
    return path(name);
  }
  std::string sensorWith(const std::string& name, const std::string& pointer, const Json& value) const {
    Json sensor = readJsonFile(assetPath("sensors/he2016.json"));
    sensor[Json::json_pointer(pointer)] = value;
    return write(name, sensor.dump());
  }
  std::string flatImage(const std::string& name, int width, int height, std::uint16_t value) const {
    writeImage16(path(name), width, height, std::vector<std::uint16_t>(std::size_t(width) * height, value));
    return path(name);
  }
  static void expectError(const Outcome& outcome, int code, const std::string& fragment) {
    EXPECT_EQ(outcome.exit_code, code) << outcome.output;
    EXPECT_NE(outcome.output.find(fragment), std::string::npos) << outcome.output;
    EXPECT_EQ(outcome.output.find("internal error"), std::string::npos) << outcome.output;
  }
};

TEST_F(Cli, UsageErrorsExitWithTwo) {
  expectError(starcal("detect --no-such-option x.png"), 2, "see --help");
  expectError(starcal(""), 2, "subcommand");
  expectError(starcal("render --random 0"), 2, "--random");
  // Malformed values are usage errors too, never silently bent into something else.
  expectError(starcal("run --pointing 10,35 --out " + path("p")), 2, "'10,35' is not RA,DEC,ROLL");
  expectError(starcal("run --seed -1 --out " + path("s")), 2, "'-1' is not a whole number");
  expectError(starcal("run --from-images " + path("") + " --frames 3 --fov-deg 10"), 2, "--frames excludes --from-images");
  const Outcome version = starcal("--version");
  EXPECT_EQ(version.exit_code, 0);
  EXPECT_EQ(version.output.rfind("starcal ", 0), 0u) << version.output;
}

TEST_F(Cli, AMovingCamerasAndAClutteredDetectorsOptionsAreCheckedNamingTheOption) {
  expectError(starcal("render --pointing 10,20,0 --rate-deg-s 0,1 --out " + path("m")), 2, "--rate-deg-s: \"0,1\" is not WX,WY,WZ");
  expectError(starcal("render --pointing 10,20,0 --rate-deg-s 0,120,0 --out " + path("m")), 2, "within +-90 deg/s");
  expectError(starcal("render --pointing 10,20,0 --exposure-ms 200 --interval-ms 100 --out " + path("m")), 2,
              "--interval-ms: 100 ms is shorter than the exposure (200 ms)");
  expectError(starcal("render --random 3 --interval-ms 100 --out " + path("m")), 2, "--interval-ms: a sequence starts at one --pointing");
  expectError(starcal("render --random 3 --hot-pixels 10 --no-hot-pixels --out " + path("m")), 2, "--hot-pixels and --no-hot-pixels");
  expectError(starcal("eval-detect --random 3 --stray-light 2"), 2, "--stray-light: a fraction of full scale");
  expectError(starcal("eval-identify --random 3 --track"), 2, "--track: give --interval-ms");
}

TEST_F(Cli, AMisspeltOptionOrCommandIsAnsweredWithTheNearestName) {
  expectError(starcal("run --from-image " + path("photos") + " --fov-deg 10"), 2, "did you mean --from-images?");
  expectError(starcal("calibrate --modle joint x.id.json"), 2, "did you mean --model?");
  expectError(starcal("calibrat x.id.json"), 2, "did you mean calibrate?");
  // Nothing near: no guess.
  const Outcome far = starcal("detect --completely-unknown x.png");
  EXPECT_EQ(far.exit_code, 2);
  EXPECT_EQ(far.output.find("did you mean"), std::string::npos) << far.output;
}

TEST_F(Cli, MissingEmptyDirectoryAndCorruptImages) {
  expectError(starcal("detect " + path("missing.png") + " --out " + path("o")), 3, "missing.png: no such file");
  expectError(starcal("detect " + write("empty.png", "") + " --out " + path("o")), 3, "empty.png: file is empty");
  expectError(starcal("detect " + dir_.string() + " --out " + path("o")), 3, "is a directory");
  expectError(starcal("detect " + write("noise.png", std::string(5000, 'x')) + " --out " + path("o")), 3,
              "noise.png: cannot read image");
}

// A path that cannot be looked at is named by its own errno, not "no such file": here a symbolic
// link to itself (ELOOP), as an image, a folder of images, a sensor file and a catalog.
TEST_F(Cli, ASymbolicLinkLoopIsNamedAsOneWhereverAPathIsRead) {
  for (const char* name : {"loop.png", "loop", "loop.json", "loop.csv"}) fs::create_symlink(name, path(name));
  const std::string loop = ": too many levels of symbolic links";
  expectError(starcal("detect " + path("loop.png") + " --out " + path("o")), 3, path("loop.png") + loop);
  expectError(starcal("run --quiet --from-images " + path("loop") + " --fov-deg 10 --out " + path("o")), 3, path("loop") + loop);
  expectError(starcal("run --quiet --frames 1 --sensor " + path("loop.json") + " --out " + path("o")), 3, path("loop.json") + loop);
  expectError(starcal("run --quiet --frames 1 --catalog " + path("loop.csv") + " --out " + path("o")), 3,
              path("loop.csv") + ": cannot open star catalog (too many levels of symbolic links)");
  // The errno that always read "no such file" still does, and a missing folder says so.
  expectError(starcal("run --quiet --from-images " + path("absent") + " --fov-deg 10 --out " + path("o")), 3,
              path("absent") + ": no such folder");
}

TEST_F(Cli, TruncatedImageIsRefused) {
  const std::string good = flatImage("good.png", 256, 256, 100);
  std::ifstream in(good, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string cut = write("cut.png", bytes.substr(0, bytes.size() / 2));
  expectError(starcal("detect " + cut + " --out " + path("o")), 3, "cut.png");
}

// A PNG whose header claims 60000 x 60000 pixels (and holds none) is refused before allocating.
TEST_F(Cli, HugeImageHeaderIsRefusedNotAllocated) {
  auto crc32 = [](const std::string& data) {
    unsigned long crc = 0xFFFFFFFFUL;
    for (unsigned char c : data) {
      crc ^= c;
      for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320UL & (0UL - (crc & 1)));
    }
    return crc ^ 0xFFFFFFFFUL;
  };
  auto be32 = [](unsigned long v) {
    return std::string{char(v >> 24), char(v >> 16), char(v >> 8), char(v)};
  };
  const std::string ihdr = "IHDR" + be32(60000) + be32(60000) + std::string{8, 0, 0, 0, 0};
  const std::string idat = "IDAT" + std::string("\x78\x9c\x03\x00", 4);
  const std::string png = std::string("\x89PNG\r\n\x1a\n", 8) + be32(13) + ihdr + be32(crc32(ihdr)) + be32(4) + idat +
                          be32(crc32(idat)) + be32(0) + "IEND" + be32(crc32("IEND"));
  expectError(starcal("detect " + write("huge.png", png) + " --out " + path("o")), 3, "larger than starcal accepts");
}

// PNG needs no plugin; other formats name the plugin they could not find.
// PNG, JPEG and TIFF are read inside core; only the other formats (FITS) need OpenImageIO's plugin.
TEST_F(Cli, WithoutTheImagePluginPngJpegTiffStillWorkAndOtherFormatsSayWhy) {
  const std::string png = flatImage("flat.png", 1024, 1024, 100);
  const std::string tif = flatImage("flat.tif", 1024, 1024, 100);
  const std::string fits = flatImage("flat.fits", 1024, 1024, 100);
  const std::string missing = "STARCAL_IMAGE_PLUGIN=" + path("no-such-plugin.so") + " ";
  auto without_plugin = [&](const std::string& arguments) { return starcal(arguments, missing); };
  EXPECT_EQ(without_plugin("detect " + png + " --out " + path("o")).exit_code, 0);
  EXPECT_EQ(without_plugin("detect " + tif + " --out " + path("o")).exit_code, 0);
  const Outcome other = without_plugin("detect " + fits + " --out " + path("o"));
  expectError(other, 3, "flat.fits: cannot read or write this format: the image plugin libstarcal_image_io.so was not found");
  EXPECT_NE(other.output.find("(looked for " + path("no-such-plugin.so") + ")"), std::string::npos) << other.output;
}

TEST_F(Cli, ImageOfTheWrongSizeForTheSensorIsRefused) {
  expectError(starcal("detect " + flatImage("small.png", 512, 384, 100) + " --sensor " + assetPath("sensors/he2016.json") +
                      " --out " + path("o")),
              3, "image is 512x384 but the camera is 1024x1024");
}

TEST_F(Cli, ColourEightBitAndOddSizedImagesAreAccepted) {
  std::vector<std::uint8_t> rgb(300 * 200 * 3, 20);
  writeImageRgb8(path("colour.png"), 300, 200, rgb);
  const Outcome outcome = starcal("detect " + path("colour.png") + " --out " + path("o"));
  EXPECT_EQ(outcome.exit_code, 0) << outcome.output;
  const SpotList spots = loadSpots(path("o/colour.spots.json"));
  EXPECT_EQ(spots.width_px, 300);
  EXPECT_EQ(spots.height_px, 200);
}

TEST_F(Cli, BlackSaturatedAndNoiseFramesGiveNoStarsAndAFailedIdentification) {
  for (const auto& [name, value] : {std::pair{"black.png", 0}, std::pair{"saturated.png", 4095}}) {
    const std::string image = flatImage(name, 1024, 1024, static_cast<std::uint16_t>(value));
    ASSERT_EQ(starcal("detect " + image + " --out " + path("o")).exit_code, 0);
    const std::string spots = path(std::string("o/") + fs::path(name).stem().string() + ".spots.json");
    EXPECT_TRUE(loadSpots(spots).spots.empty());
    ASSERT_EQ(starcal("identify " + spots + " --out " + path("o")).exit_code, 0);
    const Identification id = loadIdentification(path(std::string("o/") + fs::path(name).stem().string() + ".id.json"));
    EXPECT_FALSE(id.solved);
    EXPECT_NE(id.reason.find("too few spots"), std::string::npos);
  }
}

// Nothing to fit is said as such, whatever the model asked for, with each frame's own reason.
TEST_F(Cli, CalibrateOfFramesNoneOfWhichWasIdentifiedNamesThemAndTheirReasons) {
  for (const auto& [name, value] : {std::pair{"black.png", 0}, std::pair{"saturated.png", 4095}}) {
    ASSERT_EQ(starcal("detect " + flatImage(name, 1024, 1024, static_cast<std::uint16_t>(value)) + " --quiet --out " + path("o")).exit_code, 0);
  }
  ASSERT_EQ(starcal("identify " + path("o") + "/*.spots.json --quiet --out " + path("o")).exit_code, 0);
  const Outcome outcome = starcal("calibrate " + path("o") + " --model joint --out " + path("c.json"));
  expectError(outcome, 4, "no frame was identified in 2 frame(s), so there is nothing to calibrate: ");
  EXPECT_NE(outcome.output.find("black.id.json: too few spots"), std::string::npos) << outcome.output;
  EXPECT_NE(outcome.output.find("saturated.id.json: too few spots"), std::string::npos) << outcome.output;
  EXPECT_EQ(outcome.output.find("paper model"), std::string::npos) << outcome.output;
  EXPECT_EQ(outcome.output.find("0 star pairs"), std::string::npos) << outcome.output;
  EXPECT_FALSE(fs::exists(path("c.json")));
}

TEST_F(Cli, OneBadFrameInABatchIsSkippedAndTheOthersComplete) {
  const std::string good = flatImage("good.png", 128, 128, 100);
  const Outcome outcome = starcal("detect " + good + " " + write("bad.png", "garbage") + " --out " + path("o"));
  EXPECT_EQ(outcome.exit_code, 3);
  EXPECT_NE(outcome.output.find("bad.png"), std::string::npos);
  EXPECT_NE(outcome.output.find("frame skipped"), std::string::npos);
  EXPECT_TRUE(fs::exists(path("o/good.spots.json")));
}

TEST_F(Cli, MalformedAndIncompleteJsonNameTheFileAndField) {
  const std::string spots = path("x.spots.json");
  expectError(starcal("identify " + write("bad.spots.json", "{\"width_px\": 10,") + " --out " + path("o")), 3,
              "bad.spots.json: not valid JSON");
  Json sensor = readJsonFile(assetPath("sensors/he2016.json"));
  sensor["nominal_camera"].erase("focal_mm");
  expectError(starcal("render --random 1 --sensor " + write("incomplete.json", sensor.dump()) + " --out " + path("o")), 3,
              "incomplete.json: field 'nominal_camera.focal_mm' is missing");
  expectError(starcal("render --random 1 --sensor " + write("type.json", "[1,2]") + " --out " + path("o")), 3,
              "type.json: top level must be a JSON object");
}

TEST_F(Cli, AbsurdSensorValuesAreRefused) {
  const auto render = [&](const std::string& sensor) { return starcal("render --random 1 --sensor " + sensor + " --out " + path("o")); };
  expectError(render(write("inf.json", [] {
                Json s = readJsonFile(assetPath("sensors/he2016.json"));
                std::string text = s.dump();
                text.replace(text.find("43.56"), 5, "1e999");
                return text;
              }())),
              3, "inf.json");
  expectError(render(sensorWith("pitch.json", "/nominal_camera/pitch_mm", 0.0)), 3, "'nominal_camera.pitch_mm' must be in (0, 1] mm");
  expectError(render(sensorWith("exposure.json", "/photometry/exposure_s", -0.1)), 3, "'photometry.exposure_s' must lie in");
  expectError(render(sensorWith("fov.json", "/true_camera/focal_mm", 0.001)), 3, "180 degrees or more");
  expectError(render(sensorWith("q1.json", "/true_camera/q1", -0.05)), 3, "non-invertible");
  expectError(render(sensorWith("negative.json", "/detector/read_noise_e", -1.0)), 3, "'detector.read_noise_e' must lie in");
  expectError(render(sensorWith("width.json", "/nominal_camera/width_px", 1.5)), 3, "'nominal_camera.width_px' must be an integer");
}

TEST_F(Cli, MissingOrCorruptCatalogIsRefused) {
  expectError(starcal("render --random 1 --catalog " + path("none.csv") + " --out " + path("o")), 3,
              "none.csv: cannot open star catalog");
  expectError(starcal("render --random 1 --catalog " + write("bad.csv", "hello\n1,2,3\n") + " --out " + path("o")), 3,
              "bad.csv: not a starcal catalog");
  expectError(starcal("render --random 1 --catalog " + write("row.csv", "hr,ra_deg,dec_deg,vmag,name\n5,400,0,1,x\n") +
                      " --out " + path("o")),
              3, "row.csv:2: ra_deg outside [0, 360)");
}

// Data of another size than the camera given are refused (bad input); with no camera given, the
// default rendering preset is not silently assumed for them: the user is told to give the camera.
TEST_F(Cli, SpotsAndIdentificationsFromAnotherSensorAreRefused) {
  SpotList spots;
  spots.width_px = 2048;
  spots.height_px = 2048;
  writeJsonFile(path("other.spots.json"), toJson(spots));
  expectError(starcal("identify " + path("other.spots.json") + " --out " + path("o") + " --sensor " +
                      assetPath("sensors/he2016.json")),
              3, "other.spots.json: the spots' image is 2048x2048 but the camera is 1024x1024");
  expectError(starcal("identify " + path("other.spots.json") + " --out " + path("o")), 2,
              "other.spots.json: the data are 2048x2048 px, not the default camera's (he2016.json, 1024x1024): give the camera");
  Identification id;
  id.width_px = 640;
  id.height_px = 480;
  writeJsonFile(path("other.id.json"), toJson(id));
  expectError(starcal("calibrate " + path("other.id.json") + " --out " + path("cal.json") + " --sensor " +
                      assetPath("sensors/he2016.json")),
              3, "other.id.json: the identification's image is 640x480 but the camera is");
  expectError(starcal("calibrate " + path("other.id.json") + " --out " + path("cal.json")), 2, "give the camera");
}

TEST_F(Cli, CalibrationWithoutEnoughDataSaysSoWithExitCodeFour) {
  Identification id;
  id.width_px = id.height_px = 1024;
  id.solved = true;
  id.matches = {{0, hrStar(2491), 100.0, 100.0}, {1, hrStar(2294), 300.0, 500.0}};
  writeJsonFile(path("few.id.json"), toJson(id));
  expectError(starcal("calibrate " + path("few.id.json") + " --out " + path("cal.json")), 4,
              "few.id.json");
  expectError(starcal("calibrate " + path("few.id.json") + " --out " + path("cal.json")), 4, "degenerate geometry");
  EXPECT_FALSE(fs::exists(path("cal.json")));
}

// Frames that are not written are still detected, from memory: --save-frames none writes no
// image and gives the same summary as a run that writes them all; first writes one.
TEST_F(Cli, RunWithoutSavingFramesDetectsFromMemoryAndGivesTheSameResults) {
  ASSERT_EQ(starcal("run --frames 3 --seed 4 --quiet --out " + path("all")).exit_code, 0);
  const Outcome none = starcal("run --frames 3 --seed 4 --save-frames none --quiet --out " + path("none"));
  ASSERT_EQ(none.exit_code, 0) << none.output;
  ASSERT_EQ(starcal("run --frames 3 --seed 4 --save-frames first --quiet --out " + path("first")).exit_code, 0);
  EXPECT_TRUE(fs::exists(path("all/frame_0002.png")));
  EXPECT_FALSE(fs::exists(path("none/frame_0000.png")));
  EXPECT_TRUE(fs::exists(path("first/frame_0000.png")));
  EXPECT_FALSE(fs::exists(path("first/frame_0001.png")));
  // A .wcs describes an image: only frames written as images get one.
  EXPECT_TRUE(fs::exists(path("all/frame_0001.wcs")));
  EXPECT_TRUE(fs::exists(path("first/frame_0000.wcs")));
  EXPECT_FALSE(fs::exists(path("first/frame_0001.wcs")));
  EXPECT_FALSE(fs::exists(path("none/frame_0000.wcs")));
  EXPECT_EQ(readJsonFile(path("none/summary.json")), readJsonFile(path("all/summary.json")));
  EXPECT_EQ(readJsonFile(path("none/run.json"))["save_frames"].get<std::string>(), "none");
  // A resumed run without images takes its complete frames as they are.
  const Outcome resumed = starcal("run --frames 3 --seed 4 --save-frames none --quiet --resume --out " + path("none"));
  EXPECT_EQ(resumed.exit_code, 0) << resumed.output;
  EXPECT_EQ(readJsonFile(path("none/timings.json"))["frames_taken_from_an_earlier_run"].get<int>(), 3);
  expectError(starcal("run --from-images " + path("all") + " --fov-deg 20 --save-frames none --out " + path("x")), 2,
              "--from-images excludes --save-frames");
}

// One calibration is of one camera: identifications from two runs, or made with two cameras,
// are refused unless --allow-mixed; without a camera flag calibrate starts from the camera the
// files were identified with.
TEST_F(Cli, CalibrateRefusesIdentificationsOfDifferentRunsOrCamerasUnlessAllowed) {
  ASSERT_EQ(starcal("run --frames 2 --seed 1 --quiet --out " + path("a")).exit_code, 0);
  ASSERT_EQ(starcal("run --frames 2 --seed 2 --quiet --out " + path("b")).exit_code, 0);
  const std::string both = path("a/frame_0000.id.json") + " " + path("b/frame_0000.id.json");
  expectError(starcal("calibrate " + both + " --out " + path("mixed.json")), 3, "from another run than");
  expectError(starcal("calibrate " + both + " --out " + path("mixed.json")), 3, "seed: 1");
  EXPECT_FALSE(fs::exists(path("mixed.json")));
  const Outcome allowed = starcal("calibrate " + both + " --allow-mixed --out " + path("mixed.json"));
  EXPECT_EQ(allowed.exit_code, 0) << allowed.output;
  // Files of one run are one camera.
  const Outcome one_run = starcal("calibrate " + path("a/frame_0000.id.json") + " " + path("a/frame_0001.id.json") + " --out " +
                                  path("one.json"));
  EXPECT_EQ(one_run.exit_code, 0) << one_run.output;
  // A run's folder stands for all its .id.json files.
  const Outcome folder = starcal("calibrate " + path("a") + " --out " + path("folder.json"));
  EXPECT_EQ(folder.exit_code, 0) << folder.output;
  EXPECT_EQ(readJsonFile(path("folder.json")), readJsonFile(path("one.json")));
  expectError(starcal("calibrate " + dir_.string() + " --out " + path("x.json")), 3, "holds no .id.json files");
  // The same frame identified with another nominal focal length is another camera.
  Identification other = loadIdentification(path("a/frame_0001.id.json"));
  ASSERT_TRUE(other.nominal_camera.has_value());
  other.nominal_camera->focal_mm *= 1.05;
  fs::create_directories(path("c"));
  writeJsonFile(path("c/other.id.json"), toJson(other));
  expectError(starcal("calibrate " + path("a/frame_0000.id.json") + " " + path("c/other.id.json") + " --out " + path("x.json")), 3,
              "identified with another camera than");
}

}  // namespace
}  // namespace starcal

namespace starcal {
namespace {

TEST_F(Cli, RunFolderIsCompleteAndSummaryMatchesTheReport) {
  const Outcome outcome = starcal("run --frames 6 --seed 11 --quiet --out " + path("run"));
  ASSERT_EQ(outcome.exit_code, 0) << outcome.output;
  for (int i = 0; i < 6; ++i) {
    char stem[32];
    std::snprintf(stem, sizeof stem, "run/frame_%04d", i);
    for (const char* suffix : {".png", ".truth.json", ".spots.json", ".id.json"}) {
      EXPECT_TRUE(fs::exists(path(std::string(stem) + suffix))) << stem << suffix;
    }
  }
  for (const char* file : {"summary.json", "timings.json", "report.html", "calibration_joint_all.json", "calibration_joint_all.yaml"}) {
    EXPECT_TRUE(fs::exists(path(std::string("run/") + file))) << file;
  }
  const Json summary = readJsonFile(path("run/summary.json"));
  EXPECT_EQ(summary["frames"].get<int>(), 6);
  std::ifstream html_file(path("run/report.html"));
  const std::string html((std::istreambuf_iterator<char>(html_file)), std::istreambuf_iterator<char>());
  // The report prints the same numbers the summary holds.
  char expected[64];
  std::snprintf(expected, sizeof expected, "%.4f px", summary["detection"]["centroid_snr_ge_20"]["rms_per_axis_px"].get<double>());
  EXPECT_NE(html.find(expected), std::string::npos) << expected;
  for (const auto& c : summary["calibrations"]) {
    if (!c.value("determined", true)) continue;
    std::snprintf(expected, sizeof expected, "%.5f &plusmn;", c["parameters"]["f_mm"]["value"].get<double>());
    EXPECT_NE(html.find(expected), std::string::npos) << expected;
  }
  std::snprintf(expected, sizeof expected, "%d frames, %d identified", summary["frames"].get<int>(),
                summary["frames_identified"].get<int>());
  EXPECT_NE(html.find(expected), std::string::npos) << expected;
  // Focal errors of the fits span orders of magnitude: their plot has a log axis (ticks 1, 10, ...),
  // says so, and names each fit under its tick.
  const std::size_t plot = html.find("|Focal length error| vs truth");
  ASSERT_NE(plot, std::string::npos);
  const std::size_t plot_end = html.find("class=\"plot\"", plot);  // the next plot, if any
  EXPECT_NE(html.find(">10</text>", plot), std::string::npos);
  EXPECT_LT(html.find("\u00b5m (log scale)", plot), plot_end);
  EXPECT_LT(html.find(">joint</text>", plot), plot_end);
  EXPECT_EQ(html.find("e+300"), std::string::npos);
  // The header's wall time is the one timings.json records.
  const Json timings = readJsonFile(path("run/timings.json"));
  std::snprintf(expected, sizeof expected, "Wall time %.2f s", timings["wall_s"].get<double>());
  EXPECT_NE(html.find(expected), std::string::npos) << expected;
}

// PNG and TIFF hold 16-bit counts, FITS holds them as float: all three are read back to the
// same counts and detected to the same spots, bit for bit.
TEST_F(Cli, TheSameFramesAsPngTiffAndFitsGiveIdenticalSpots) {
  const std::string sensor = assetPath("sensors/he2016.json");
  std::vector<Json> spots_by_format;
  for (const std::string format : {"png", "tif", "fits"}) {
    ASSERT_EQ(starcal("render --random 2 --seed 9 --quiet --sensor " + sensor + " --format " + format + " --out " +
                      path(format))
                  .exit_code,
              0);
    const Outcome detect = starcal("detect " + path(format) + "/frame_0000." + format + " " + path(format) +
                                   "/frame_0001." + format + " --quiet --sensor " + sensor + " --out " +
                                   path(format + "-spots"));
    ASSERT_EQ(detect.exit_code, 0) << detect.output;
    Json both = Json::array();
    for (const char* frame : {"/frame_0000.spots.json", "/frame_0001.spots.json"}) {
      Json spots = readJsonFile(path(format + "-spots") + frame)["spots"];
      ASSERT_GT(spots.size(), 20u) << format;
      both.push_back(spots);
    }
    spots_by_format.push_back(both);
  }
  EXPECT_EQ(spots_by_format[1], spots_by_format[0]) << "TIFF differs from PNG";
  EXPECT_EQ(spots_by_format[2], spots_by_format[0]) << "FITS differs from PNG";
}

// Real cameras: another size and pitch, 8-bit, colour JPEG; no truth, so no truth metrics.
TEST_F(Cli, FromImagesWorksOnNonSquareEightBitColourJpegs) {
  const std::string sensor = assetPath("sensors/narrow-8bit.json");
  ASSERT_EQ(starcal("render --random 8 --seed 4 --quiet --sensor " + sensor + " --out " + path("frames")).exit_code, 0);
  fs::create_directories(path("photos"));
  for (const auto& entry : fs::directory_iterator(path("frames"))) {
    if (entry.path().extension() != ".png") continue;
    const LoadedImage grey = loadImage(entry.path().string());
    std::vector<std::uint8_t> rgb;
    for (float v : grey.image.pixels) {
      const auto byte = static_cast<std::uint8_t>(std::min(255.0f, v));
      rgb.insert(rgb.end(), {byte, byte, byte});
    }
    writeImageRgb8(path("photos/" + entry.path().stem().string() + ".jpg"), grey.image.width, grey.image.height, rgb);
  }
  const Outcome outcome = starcal("run --from-images " + path("photos") + " --sensor " + sensor + " --out " + path("out"));
  EXPECT_EQ(outcome.exit_code, 0) << outcome.output;
  const Json summary = readJsonFile(path("out/summary.json"));
  EXPECT_EQ(summary["frames"].get<int>(), 8);
  EXPECT_GE(summary["frames_identified"].get<int>(), 6) << outcome.output;
  EXPECT_FALSE(summary.contains("detection"));  // needs truth: left out, not faked
  const Json joint = summary["calibrations"][0];
  ASSERT_TRUE(joint.value("determined", true)) << joint.dump();
  EXPECT_NEAR(joint["camera"]["focal_mm"].get<double>(), 35.2, 0.05);
  EXPECT_TRUE(fs::exists(path("out/report.html")));
}

// The same photographs with only the field of view known: the camera from --fov-deg and the
// image size, a WCS beside every solved frame; without any camera the field is searched.
TEST_F(Cli, FromImagesWithOnlyAFieldOfViewSolvesAndWritesAWcsPerFrame) {
  const std::string sensor = assetPath("sensors/narrow-8bit.json");
  ASSERT_EQ(starcal("render --random 4 --seed 5 --quiet --sensor " + sensor + " --out " + path("frames")).exit_code, 0);
  fs::create_directories(path("photos"));
  for (const auto& entry : fs::directory_iterator(path("frames"))) {
    if (entry.path().extension() == ".png") fs::copy(entry.path(), path("photos/" + entry.path().filename().string()));
  }
  // narrow-8bit: 1280 px of 6 um behind a 35 mm lens, 12.5 deg across; told 12 deg (4 % off).
  const Outcome outcome = starcal("run --from-images " + path("photos") + " --fov-deg 12 --out " + path("out"));
  EXPECT_EQ(outcome.exit_code, 0) << outcome.output;
  const Json summary = readJsonFile(path("out/summary.json"));
  EXPECT_GE(summary["frames_identified"].get<int>(), 3) << outcome.output;
  EXPECT_EQ(summary["sensor"].get<std::string>(), "--fov-deg 12");
  int wcs_files = 0, calibrated_wcs_files = 0;
  for (const auto& entry : fs::directory_iterator(path("out"))) {
    const std::string name = entry.path().filename().string();
    const bool calibrated = name.ends_with(".calibrated.wcs");
    calibrated_wcs_files += calibrated;
    wcs_files += !calibrated && entry.path().extension() == ".wcs";
  }
  EXPECT_EQ(wcs_files, summary["frames_identified"].get<int>());
  EXPECT_EQ(calibrated_wcs_files, summary["frames_identified"].get<int>());  // through the recommended calibration
  // No pitch was given: the calibration is printed in pixels and OpenCV's k1, never in the
  // millimetres of a pitch nobody measured; the JSON says the pitch is assumed and gives pixels.
  EXPECT_NE(outcome.output.find("joint all  : f "), std::string::npos) << outcome.output;
  EXPECT_EQ(outcome.output.find(" mm"), std::string::npos) << outcome.output;
  EXPECT_EQ(outcome.output.find("um)"), std::string::npos) << outcome.output;
  const Json joint = readJsonFile(path("out/calibration_joint_all.json"));
  EXPECT_FALSE(joint["camera"]["pitch_known"].get<bool>());
  EXPECT_NEAR(joint["camera_px"]["focal_px"].get<double>(),
              joint["camera"]["focal_mm"].get<double>() / joint["camera"]["pitch_mm"].get<double>(), 1e-9);
  // Every identified frame's pointing in frames.csv and summary.json, as its .id.json has it.
  std::ifstream table(path("out/frames.csv"));
  std::string line;
  std::getline(table, line);
  EXPECT_EQ(line.rfind("index,image,status,matches,predicted_stars,centre_ra_deg,centre_dec_deg,roll_deg,pixel_scale_arcsec", 0), 0u);
  int pointings = 0;
  while (std::getline(table, line)) {
    std::vector<std::string> fields;
    std::stringstream row(line);
    for (std::string field; std::getline(row, field, ',');) fields.push_back(field);
    if (fields.size() < 7 || fields[2] != "identified") continue;
    const std::string stem = fields[1].substr(0, fields[1].rfind('.'));
    const Json id = readJsonFile(path("out/" + stem + ".id.json"));
    EXPECT_NEAR(std::stod(fields[5]), id["centre_ra_deg"].get<double>(), 1e-9) << line;
    EXPECT_NEAR(std::stod(fields[6]), id["centre_dec_deg"].get<double>(), 1e-9) << line;
    const Json& listed = summary["pointings"].at(pointings);
    EXPECT_EQ(listed["image"], fields[1]);
    EXPECT_NEAR(listed["centre_ra_deg"].get<double>(), id["centre_ra_deg"].get<double>(), 1e-9);
    ++pointings;
  }
  EXPECT_EQ(pointings, summary["frames_identified"].get<int>());
  // With no camera at all the field is searched over every field identification supports.
  const Outcome unknown = starcal("run --from-images " + path("photos") + " --quiet --out " + path("out2"));
  EXPECT_EQ(unknown.exit_code, 0) << unknown.output;
  EXPECT_NE(unknown.output.find("searched in 1:60 (no camera given)"), std::string::npos) << unknown.output;
  const std::string searched = readJsonFile(path("out2/summary.json"))["sensor"].get<std::string>();
  EXPECT_EQ(searched.rfind("no camera given: fields 1:60 (searched: 12.", 0), 0u) << searched;
  expectError(starcal("run --from-images " + path("photos") + " --fov-deg 12 --sensor " + sensor + " --out " + path("out3")), 2,
              "excludes");
  expectError(starcal("identify x.spots.json --focal-mm 35"), 2, "requires --pitch-mm");
}

// Below the narrowest field identification supports, a camera is refused before any work,
// naming that limit: never a search that fails with advice to widen --focal-tolerance.
TEST_F(Cli, AFieldNarrowerThanIdentificationSupportsIsRefusedUpFront) {
  const std::string image = flatImage("narrow.png", 1024, 1024, 100);
  fs::create_directories(path("photos"));
  fs::copy(image, path("photos/narrow.png"));
  const Outcome run = starcal("run --from-images " + path("photos") + " --fov-deg 0.8 --out " + path("out"));
  expectError(run, 3, "is narrower than identification supports (1 deg and wider)");
  EXPECT_EQ(run.output.find("--focal-tolerance allows"), std::string::npos) << run.output;
  EXPECT_FALSE(fs::exists(path("out/run.json"))) << "the folder was claimed before the refusal";
  expectError(starcal("run --from-images " + path("photos") + " --fov-deg 0.5:0.8 --out " + path("out2")), 3,
              "--fov-deg 0.5:0.8: the whole range is narrower than identification supports");
  expectError(starcal("eval-identify --random 1 --fov-deg 0.5:0.8"), 3, "--fov-deg 0.5:0.8: the whole range is narrower");
}

// One calibration is of one camera: a folder of frames of three sizes (the shipped frames: 507,
// 512 and 1280 x 960 px) is refused naming the sizes, never run on the first camera with the
// others skipped; with the field searched, each size is a camera of its own, calibrated apart.
TEST_F(Cli, AFolderOfThreeCamerasIsRefusedNamingThemOrEachIsSearchedAndCalibrated) {
  const std::string photos = assetPath("real-frames");
  expectError(starcal("run --from-images " + photos + " --fov-deg 10.2 --out " + path("one")), 2,
              "holds frames of 3 cameras: 507x507 (4 frames), 1280x960 (4), 512x512 (3); give one folder per camera");
  EXPECT_FALSE(fs::exists(path("one/summary.json")));
  const Outcome searched = starcal("run --from-images " + photos + " --fov-deg 2:60 --quiet --out " + path("each"));
  ASSERT_EQ(searched.exit_code, 0) << searched.output;
  for (const char* size : {"507x507", "1280x960", "512x512"}) {
    const Json summary = readJsonFile(path("each/" + std::string(size) + "/summary.json"));
    EXPECT_EQ(summary["frames_identified"], summary["frames"]) << size;
    EXPECT_TRUE(summary["failures"].empty()) << size << ": " << summary["failures"];
    EXPECT_TRUE(fs::exists(path("each/" + std::string(size) + "/calibration_joint_all.json"))) << size;
    EXPECT_NE(searched.output.find("== camera " + std::string(size)), std::string::npos) << searched.output;
    // Where each frame points, in summary.json as in its .id.json.
    for (const Json& pointing : summary["pointings"]) {
      const std::string image = pointing["image"].get<std::string>();
      const Json id = readJsonFile(path("each/" + std::string(size) + "/" + image.substr(0, image.rfind('.')) + ".id.json"));
      EXPECT_NEAR(pointing["centre_ra_deg"].get<double>(), id["centre_ra_deg"].get<double>(), 1e-9) << image;
      EXPECT_NEAR(pointing["centre_dec_deg"].get<double>(), id["centre_dec_deg"].get<double>(), 1e-9) << image;
    }
    EXPECT_EQ(summary["pointings"].size(), summary["frames_identified"].get<std::size_t>()) << size;
  }
  // Pixels, not the millimetres of a pitch nobody gave.
  EXPECT_NE(searched.output.find("joint all  : f "), std::string::npos);
  EXPECT_NE(searched.output.find(" px  principal point ("), std::string::npos);
  EXPECT_EQ(searched.output.find(" mm "), std::string::npos) << searched.output;
}

// The reasons frames were not identified, with their kinds, survive a merge that reads only the
// shards' summaries: the "most common reason" and the hint are those of one run of the frames.
// A 1x1 thumbnail that sorts before the frames was taken for the camera (its pixel count, then a
// focal-tolerance hint and exit 4), or for a second camera. It is a frame that cannot be used:
// skipped with a line naming it and saying why (exit 3), the frames solved, whatever the door.
TEST_F(Cli, AThumbnailSortedFirstAmongTheFramesIsSkippedNamingItNeverTakenForTheCamera) {
  const Outcome rendered = starcal("run --quiet --frames 3 --seed 5 --out " + path("rendered"));
  ASSERT_EQ(rendered.exit_code, 0) << rendered.output;
  fs::create_directories(path("photos"));
  for (int k = 0; k < 3; ++k) {
    const std::string name = "frame_000" + std::to_string(k) + ".png";
    fs::copy_file(path("rendered/" + name), path("photos/" + name));
  }
  flatImage("photos/00-thumbnail.png", 1, 1, 100);
  const std::string skipped = path("photos/00-thumbnail.png") + ": image of 1x1 pixels is too small to hold stars (a thumbnail?)";
  const std::string sensor = " --sensor " + assetPath("sensors/he2016.json");
  for (const std::string& camera : {sensor, std::string(" --fov-deg 19.6"), std::string(" --fov-deg 15:25")}) {
    const std::string out = path("out" + std::to_string(camera.size()));
    const Outcome run = starcal("run --quiet --from-images " + path("photos") + camera + " --out " + out);
    expectError(run, 3, skipped);
    EXPECT_NE(run.output.find("(frame skipped)"), std::string::npos) << run.output;
    EXPECT_EQ(run.output.find("focal-tolerance"), std::string::npos) << run.output;
    EXPECT_EQ(run.output.find("cameras"), std::string::npos) << run.output;
    EXPECT_EQ(readJsonFile(out + "/summary.json")["frames_identified"], 3) << camera << ": " << run.output;
  }
  const Outcome detect = starcal("detect " + path("photos/00-thumbnail.png") + " " + path("photos/frame_0000.png") +
                                 " --fov-deg 19.6 --out " + path("spots"));
  expectError(detect, 3, skipped);
  EXPECT_TRUE(fs::exists(path("spots/frame_0000.spots.json"))) << detect.output;
}

TEST_F(Cli, ACombinedMergeOfFramesThatFailedSaysWhatOneRunOfThemSays) {
  fs::create_directories(path("photos"));
  writeImage16(path("photos/a_black.png"), 1280, 960, std::vector<std::uint16_t>(1280 * 960, 40));
  std::vector<std::uint16_t> fake(1280 * 960, 100);  // bright blobs no catalog pattern explains
  for (int k = 0; k < 60; ++k) {
    const int x = 20 + (k * 397) % 1240, y = 20 + (k * 211) % 920;
    for (int dy = -2; dy <= 2; ++dy) {
      for (int dx = -2; dx <= 2; ++dx) fake[(y + dy) * 1280 + x + dx] = 3100;
    }
  }
  writeImage16(path("photos/b_fake.png"), 1280, 960, fake);
  const auto conclusion = [](const Outcome& outcome) {  // the "no solution" and "hint" lines
    std::istringstream lines(outcome.output);
    std::string said;
    for (std::string line; std::getline(lines, line);) {
      if (line.rfind("starcal: no solution", 0) == 0 || line.rfind("starcal: hint", 0) == 0) said += line + "\n";
    }
    return said;
  };
  const Outcome one = starcal("run --from-images " + path("photos") + " --fov-deg 12 --quiet --out " + path("one"));
  ASSERT_EQ(one.exit_code, 4) << one.output;
  ASSERT_NE(conclusion(one).find("(and others)"), std::string::npos) << "the frames should fail for two kinds of reason: " << one.output;
  std::string shards;
  for (int k = 1; k <= 2; ++k) {
    const std::string out = path("shard" + std::to_string(k));
    starcal("run --from-images " + path("photos") + " --fov-deg 12 --quiet --shard " + std::to_string(k) + "/2 --out " + out);
    shards += " " + out;
  }
  const Outcome combined = starcal("merge" + shards + " --combine --out " + path("combined"));
  EXPECT_EQ(combined.exit_code, 4) << combined.output;
  EXPECT_EQ(conclusion(combined), conclusion(one));
  EXPECT_EQ(readJsonFile(path("combined/summary.json"))["not_identified"], readJsonFile(path("one/summary.json"))["not_identified"]);
}

// merge --combine of a photograph campaign whose first shard holds only a black frame: that
// shard fitted nothing, the others are combined and the note says so; the counts and the frame
// table are those of fitting again.
TEST_F(Cli, MergeCombinesAPhotographCampaignWithAShardThatIdentifiedNothing) {
  ASSERT_EQ(starcal("render --random 3 --seed 5 --quiet --sensor " + assetPath("sensors/narrow-8bit.json") + " --out " + path("frames"))
                .exit_code,
            0);
  fs::create_directories(path("photos"));
  for (const auto& entry : fs::directory_iterator(path("frames"))) {
    if (entry.path().extension() == ".png") fs::copy(entry.path(), path("photos/" + entry.path().filename().string()));
  }
  writeImage16(path("photos/a_black.png"), 1280, 960, std::vector<std::uint16_t>(1280 * 960, 40));
  std::string shards;
  for (int k = 1; k <= 4; ++k) {
    const std::string out = path("shard" + std::to_string(k));
    starcal("run --from-images " + path("photos") + " --fov-deg 12 --quiet --shard " + std::to_string(k) + "/4 --out " + out);
    shards += " " + out;
  }
  ASSERT_EQ(starcal("merge" + shards + " --refit --out " + path("refit")).exit_code, 0);
  const Outcome combined = starcal("merge" + shards + " --combine --out " + path("combined"));
  ASSERT_EQ(combined.exit_code, 0) << combined.output;
  const Json refit = readJsonFile(path("refit/summary.json")), summary = readJsonFile(path("combined/summary.json"));
  EXPECT_EQ(summary["frames_identified"], refit["frames_identified"]);
  EXPECT_EQ(summary["not_identified"], refit["not_identified"]);
  EXPECT_EQ(readTextFile(path("combined/frames.csv")), readTextFile(path("refit/frames.csv")));
  const Json& joint = summary["calibrations"][0];
  EXPECT_NE(joint["note"].get<std::string>().find("determined in 3 of 4 shards only"), std::string::npos) << joint["note"];
  const double f_refit = refit["calibrations"][0]["parameters"]["f_mm"]["value"].get<double>();
  const double sigma = refit["calibrations"][0]["parameters"]["f_mm"]["standard_error"].get<double>();
  EXPECT_LT(std::abs(joint["parameters"]["f_mm"]["value"].get<double>() - f_refit), 0.2 * sigma);
}

// A camera whose field nobody knows: --fov-deg MIN:MAX searches it on the first frames, then
// the frames go on as if it had been given, through run and through detect -> identify, to the
// same focal length; calibrate, which takes the identifications' camera, refuses a range.
TEST_F(Cli, AFieldOfViewRangeIsSearchedAndEveryDoorGivesTheSameCalibration) {
  const std::string sensor = assetPath("sensors/narrow-8bit.json");
  ASSERT_EQ(starcal("render --random 4 --seed 5 --quiet --sensor " + sensor + " --out " + path("frames")).exit_code, 0);
  fs::create_directories(path("photos"));
  for (const auto& entry : fs::directory_iterator(path("frames"))) {
    if (entry.path().extension() == ".png") fs::copy(entry.path(), path("photos/" + entry.path().filename().string()));
  }
  const Outcome run = starcal("run --from-images " + path("photos") + " --fov-deg 5:40 --quiet --out " + path("out"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_NE(run.output.find("starcal: field of view 12.4"), std::string::npos) << run.output;  // 12.5 deg true
  const Json summary = readJsonFile(path("out/summary.json"));
  EXPECT_GE(summary["frames_identified"].get<int>(), 3) << run.output;
  EXPECT_EQ(summary["sensor"].get<std::string>().rfind("--fov-deg 5:40 (searched: 12.4", 0), 0u) << summary["sensor"];
  const std::string images = path("photos") + "/frame_0000.png " + path("photos") + "/frame_0001.png " + path("photos") +
                             "/frame_0002.png " + path("photos") + "/frame_0003.png";
  ASSERT_EQ(starcal("detect " + images + " --quiet --fov-deg 5:40 --out " + path("stages")).exit_code, 0);
  const Outcome identify = starcal("identify " + path("stages") + "/*.spots.json --fov-deg 5:40 --quiet --out " + path("stages"));
  ASSERT_EQ(identify.exit_code, 0) << identify.output;
  ASSERT_EQ(starcal("calibrate " + path("stages") + " --out " + path("stages/calibration.json")).exit_code, 0);
  const double from_run = readJsonFile(path("out/calibration_joint_all.json"))["camera"]["focal_mm"].get<double>();
  const double from_stages = readJsonFile(path("stages/calibration.json"))["camera"]["focal_mm"].get<double>();
  EXPECT_NEAR(from_stages / from_run, 1.0, 1e-9) << from_run << " mm by run, " << from_stages << " mm by the stages";
  expectError(starcal("calibrate " + path("stages") + " --fov-deg 5:40 --out " + path("c.json")), 2,
              "--fov-deg MIN:MAX searches the field for identify and run --from-images");
  expectError(starcal("identify " + path("stages") + "/*.spots.json --fov-deg 40:5"), 2, "is neither a field of view W nor a range");
  const Outcome none = starcal("identify " + path("stages") + "/*.spots.json --fov-deg 60:80 --quiet --out " + path("none"));
  EXPECT_EQ(none.exit_code, 4) << none.output;
  EXPECT_NE(none.output.find("no field of view in the range identifies any of the first 4 frames"), std::string::npos) << none.output;
}

// A run in which no frame is identified says so once, with the most common reason, and exits 4;
// each frame that was not identified is named with its reason on the console and in summary.json.
TEST_F(Cli, RunWithNoFrameIdentifiedExitsFourNamingTheReason) {
  fs::create_directories(path("photos"));
  writeImage16(path("photos/black.png"), 320, 240, std::vector<std::uint16_t>(320 * 240, 40));
  writeImage16(path("photos/grey.png"), 320, 240, std::vector<std::uint16_t>(320 * 240, 900));
  const Outcome outcome = starcal("run --from-images " + path("photos") + " --fov-deg 15 --out " + path("out"));
  expectError(outcome, 4, "no frame was identified (2 frames; most common reason: too few spots");
  EXPECT_NE(outcome.output.find("black.png: not identified: too few spots"), std::string::npos) << outcome.output;
  EXPECT_EQ(outcome.output.find("not determined"), std::string::npos) << outcome.output;
  const Json summary = readJsonFile(path("out/summary.json"));
  ASSERT_EQ(summary["not_identified"].size(), 2u);
  EXPECT_EQ(summary["not_identified"][0]["image"].get<std::string>(), "black.png");
  EXPECT_TRUE(summary["calibrations"].empty());
}

// A run folder belongs to one run: another run's folder is refused (naming the first
// difference) for a rerun and for --resume, unless --force, which empties it first.
TEST_F(Cli, RunFolderOfAnotherRunIsRefusedUnlessForced) {
  ASSERT_EQ(starcal("run --frames 3 --seed 1 --quiet --out " + path("f")).exit_code, 0);
  expectError(starcal("run --frames 3 --seed 7 --quiet --resume --out " + path("f")), 3,
              "cannot resume: the folder is not this run's (seed: 1 in the folder, 7 asked)");
  expectError(starcal("run --frames 2 --seed 1 --quiet --out " + path("f")), 3, "frames: 3 in the folder, 2 asked");
  fs::create_directories(path("other"));
  write("other/notes.txt", "");
  expectError(starcal("run --frames 2 --quiet --out " + path("other")), 3, "it holds no run.json");
  EXPECT_TRUE(fs::exists(path("other/notes.txt")));  // refused: nothing touched
  expectError(starcal("run --frames 2 --quiet --force --out " + path("other")), 3, "notes.txt is not one");
  EXPECT_TRUE(fs::exists(path("other/notes.txt")));  // --force deletes starcal's outputs only
  // The same run again is its own folder.
  EXPECT_EQ(starcal("run --frames 3 --seed 1 --quiet --out " + path("f")).exit_code, 0);
  EXPECT_EQ(starcal("run --frames 3 --seed 1 --quiet --resume --out " + path("f")).exit_code, 0);
  ASSERT_EQ(starcal("run --frames 2 --seed 7 --quiet --force --out " + path("f")).exit_code, 0);
  EXPECT_FALSE(fs::exists(path("f/frame_0002.png")));  // the old run's third frame went with --force
  EXPECT_EQ(readJsonFile(path("f/summary.json"))["seed"].get<int>(), 7);
  EXPECT_EQ(readJsonFile(path("f/run.json"))["frames"].get<int>(), 2);
}


// A run holds its frames' results in memory: more than 100 000 frames in one run or shard are
// refused before anything is written, naming how many shards it needs; a campaign of millions
// is split by --shard. merge fits again or combines, not both.
TEST_F(Cli, TooManyFramesInOneShardAreRefusedBeforeAnyWork) {
  expectError(starcal("run --frames 200003 --shard 1/2 --quiet --out " + path("big")), 3,
              "--frames 200003 in 2 shard(s) is more than 100000 frames in one; split it with --shard K/N, N >= 3");
  EXPECT_FALSE(fs::exists(path("big")));
  expectError(starcal("run --frames 10000001 --shard 1/1000 --quiet --out " + path("big")), 2, "--frames");
  expectError(starcal("merge a b --refit --combine --out " + path("m")), 2, "--refit excludes --combine");
}

// calibrate holds what it is told to hold and frees what it is told to free; the focal length is
// always fitted, and a parameter cannot be both.
TEST_F(Cli, CalibrateHoldsAndFreesParametersOnRequest) {
  ASSERT_EQ(starcal("run --frames 4 --seed 5 --quiet --out " + path("run")).exit_code, 0);
  const Outcome held = starcal("calibrate " + path("run") + " --hold cx,cy --out " + path("held.json"));
  ASSERT_EQ(held.exit_code, 0) << held.output;
  const Json held_json = readJsonFile(path("held.json"));
  EXPECT_EQ(held_json["parameter_order"], Json({"f_mm", "q1"}));
  EXPECT_NE(held_json["note"].get<std::string>().find("held at the nominal value on request: cx_mm, cy_mm"), std::string::npos);
  EXPECT_NE(held.output.find("note: held at the nominal value on request: cx_mm, cy_mm"), std::string::npos) << held.output;
  EXPECT_NE(held.output.find("held: cx_mm, cy_mm"), std::string::npos) << held.output;

  const Outcome freed = starcal("calibrate " + path("run") + " --free cx,cy,q1 --out " + path("free.json"));
  ASSERT_EQ(freed.exit_code, 0) << freed.output;
  EXPECT_EQ(readJsonFile(path("free.json"))["parameter_order"], Json({"f_mm", "cx_mm", "cy_mm", "q1"}));

  expectError(starcal("calibrate " + path("run") + " --hold f --out " + path("f.json")), 2, "f cannot be held");
  expectError(starcal("calibrate " + path("run") + " --hold cx --free cx --out " + path("x.json")), 2,
              "--hold and --free name the same parameter");
  expectError(starcal("calibrate " + path("run") + " --hold cz --out " + path("x.json")), 2, "'cz' is not a camera parameter");
}

// A narrow field's calibration: run holds the principal point there, and calibrate of the same
// identifications holds it too, for the same reason (one policy).
TEST_F(Cli, CalibrateDecidesWhatTheDataDetermineAsRunDoes) {
  ASSERT_EQ(starcal("run --frames 1 --seed 3 --quiet --sensor " + assetPath("sensors/narrow8.json") + " --out " + path("run"))
                .exit_code,
            0);
  const Json from_run = readJsonFile(path("run/calibration_joint_all.json"));
  ASSERT_FALSE(from_run["note"].get<std::string>().empty());  // run held something: the case this is about
  const Outcome again = starcal("calibrate " + path("run") + " --out " + path("again.json"));
  ASSERT_EQ(again.exit_code, 0) << again.output;
  const Json from_calibrate = readJsonFile(path("again.json"));
  EXPECT_EQ(from_calibrate["parameter_order"], from_run["parameter_order"]);
  EXPECT_EQ(from_calibrate["note"], from_run["note"]);
  EXPECT_EQ(from_calibrate["camera"], from_run["camera"]);
}

// The cache folder: listed with sizes, cleared of starcal's files only.
TEST_F(Cli, CacheListAndClearTouchOnlyStarcalsFiles) {
  fs::create_directories(path("cache"));
  write("cache/patterns-v4-0123456789abcdef.bin", std::string(2000, 'x'));
  write("cache/deep-catalog-v2-0123456789abcdef.bin", std::string(3000, 'x'));
  write("cache/mine.txt", "keep");
  const Outcome list = starcal("cache list --cache-dir " + path("cache"));
  EXPECT_EQ(list.exit_code, 0) << list.output;
  EXPECT_NE(list.output.find("patterns-v4-0123456789abcdef.bin"), std::string::npos) << list.output;
  EXPECT_NE(list.output.find("deep-catalog-v2-0123456789abcdef.bin"), std::string::npos) << list.output;
  EXPECT_EQ(list.output.find("mine.txt"), std::string::npos) << list.output;
  EXPECT_NE(list.output.find("0.0 MB in"), std::string::npos) << list.output;
  const Outcome clear = starcal("cache clear --cache-dir " + path("cache"));
  EXPECT_EQ(clear.exit_code, 0) << clear.output;
  EXPECT_NE(clear.output.find("removed 2 files"), std::string::npos) << clear.output;
  EXPECT_TRUE(fs::exists(path("cache/mine.txt")));
  expectError(starcal("cache tidy"), 2, "tidy");
}

// The epoch an identification used is written in it, with where it came from.
TEST_F(Cli, TheEpochGivenIsRecordedAndWithoutADateJ2000IsSaidSo) {
  ASSERT_EQ(starcal("render --frames 1 --pointing 83.8,-5.4,0 --quiet --out " + path("f")).exit_code, 0);
  ASSERT_EQ(starcal("detect " + path("f/frame_0000.png") + " --out " + path("f")).exit_code, 0);
  ASSERT_EQ(starcal("identify " + path("f/frame_0000.spots.json") + " --quiet --epoch 2026.5 --out " + path("given")).exit_code, 0);
  const Identification given = loadIdentification(path("given/frame_0000.id.json"));
  EXPECT_TRUE(given.solved) << given.reason;
  EXPECT_DOUBLE_EQ(given.epoch_year, 2026.5);
  // The bundled catalog's stars move by their Hipparcos proper motions, and the epoch says so.
  EXPECT_EQ(given.epoch_source.rfind("given (--epoch); proper motions: Hipparcos", 0), 0u) << given.epoch_source;
  EXPECT_EQ(given.star_catalog, "BSC");
  ASSERT_EQ(starcal("identify " + path("f/frame_0000.spots.json") + " --quiet --out " + path("none")).exit_code, 0);
  const Identification none = loadIdentification(path("none/frame_0000.id.json"));
  EXPECT_DOUBLE_EQ(none.epoch_year, 2000.0);
  EXPECT_NE(none.epoch_source.find("J2000.0 assumed"), std::string::npos) << none.epoch_source;
  // Moved by arcseconds in 26.5 years, the same stars are matched at either epoch.
  ASSERT_EQ(given.matches.size(), none.matches.size());
  for (std::size_t i = 0; i < given.matches.size(); ++i) EXPECT_EQ(given.matches[i].catalog_id, none.matches[i].catalog_id);
  expectError(starcal("identify " + path("f/frame_0000.spots.json") + " --epoch 3000 --out " + path("x")), 2, "--epoch");
  // inspect names the stars from the catalog the identification names.
  const Outcome inspect = starcal("inspect " + path("f/frame_0000.png") + " --id " + path("given/frame_0000.id.json") +
                                  " --out " + path("view.png"));
  EXPECT_EQ(inspect.exit_code, 0) << inspect.output;
  EXPECT_TRUE(fs::exists(path("view.png")));
}

}  // namespace
}  // namespace starcal
