// Restructuring changes no number: a small `run` (rendered), the same frames `run --from-images`,
// and a small `experiment he2016` are compared with outputs recorded before the change
// (tests/golden/, written by this test when STARCAL_RECORD_GOLDEN=1). Every JSON value and every
// number in the text files (.yaml, .wcs, table.md) must agree; floating-point values to 1e-9
// relative, so that a build with other optimisation flags (the sanitizer build) passes too.
// Files of times (timings.json) and the HTML report are not compared.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>

#include "starcal/catalog.hpp"
#include "starcal/image_io.hpp"
#include "starcal/json_io.hpp"

namespace starcal {
namespace {

namespace fs = std::filesystem;

int runStarcal(const std::string& arguments) {
  const std::string command = std::string(STARCAL_BINARY) + " " + arguments + " >/dev/null 2>&1";
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string readText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

bool numbersAgree(double recorded, double now) {
  if (recorded == now) return true;
  return std::abs(recorded - now) <= 1e-9 * std::max(std::abs(recorded), std::abs(now));
}

// Walks both documents; reports the first few differences by JSON pointer.
void compareJson(const Json& recorded, const Json& now, const std::string& where, std::vector<std::string>& differences) {
  if (differences.size() > 10) return;
  if (recorded.is_number_float() || now.is_number_float()) {
    if (!recorded.is_number() || !now.is_number() || !numbersAgree(recorded.get<double>(), now.get<double>())) {
      differences.push_back(where + ": recorded " + recorded.dump() + ", now " + now.dump());
    }
    return;
  }
  if (recorded.type() != now.type()) {
    differences.push_back(where + ": recorded " + recorded.dump() + ", now " + now.dump());
    return;
  }
  if (recorded.is_object()) {
    std::set<std::string> keys;
    for (const auto& [key, value] : recorded.items()) keys.insert(key);
    for (const auto& [key, value] : now.items()) keys.insert(key);
    for (const auto& key : keys) {
      if (!recorded.contains(key) || !now.contains(key)) {
        differences.push_back(where + "/" + key + ": present in only one of recorded and now");
        continue;
      }
      compareJson(recorded[key], now[key], where + "/" + key, differences);
    }
  } else if (recorded.is_array()) {
    if (recorded.size() != now.size()) {
      differences.push_back(where + ": " + std::to_string(recorded.size()) + " items recorded, " +
                            std::to_string(now.size()) + " now");
      return;
    }
    for (std::size_t i = 0; i < recorded.size(); ++i) compareJson(recorded[i], now[i], where + "/" + std::to_string(i), differences);
  } else if (recorded != now) {
    differences.push_back(where + ": recorded " + recorded.dump() + ", now " + now.dump());
  }
}

// Text outputs: the words must be the same and the numbers agree as numbers.
void compareText(const std::string& recorded, const std::string& now, const std::string& where,
                 std::vector<std::string>& differences) {
  static const std::regex kNumber(R"([-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)");
  auto split = [](const std::string& text, std::vector<double>& numbers) {
    numbers.clear();
    std::string words;
    std::size_t last = 0;
    for (auto it = std::sregex_iterator(text.begin(), text.end(), kNumber); it != std::sregex_iterator(); ++it) {
      words += text.substr(last, it->position() - last) + "#";
      numbers.push_back(std::stod(it->str()));
      last = it->position() + it->length();
    }
    return words + text.substr(last);
  };
  std::vector<double> recorded_numbers, now_numbers;
  const std::string recorded_words = split(recorded, recorded_numbers);
  const std::string now_words = split(now, now_numbers);
  if (recorded_words != now_words) {
    differences.push_back(where + ": the text differs beyond its numbers");
    return;
  }
  for (std::size_t i = 0; i < recorded_numbers.size(); ++i) {
    if (!numbersAgree(recorded_numbers[i], now_numbers[i])) {
      differences.push_back(where + ": number " + std::to_string(i) + " recorded " + std::to_string(recorded_numbers[i]) +
                            ", now " + std::to_string(now_numbers[i]));
      return;
    }
  }
}

// The pixels of a rendered frame, as one checksum (the frames are too large to keep).
std::string pixelChecksum(const fs::path& image_path) {
  const Image image = loadImage(image_path.string()).image;
  std::uint64_t hash = 1469598103934665603ULL;
  for (float value : image.pixels) {
    hash ^= static_cast<std::uint64_t>(std::llround(value));
    hash *= 1099511628211ULL;
  }
  return std::to_string(image.width) + "x" + std::to_string(image.height) + " fnv1a " + std::to_string(hash);
}

bool compared(const fs::path& file) {
  const std::string name = file.filename().string();
  if (name == "timings.json" || name == "report.html") return false;
  const std::string ext = file.extension().string();
  return ext == ".json" || ext == ".yaml" || ext == ".wcs" || ext == ".md" || ext == ".png";
}

// The outputs of one folder as file name -> contents (pixel checksum for images), with the
// test's own working folder (recorded in run.json) written as $WORK.
std::map<std::string, std::string> outputsOf(const fs::path& dir, const std::string& work) {
  std::map<std::string, std::string> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!compared(entry.path())) continue;
    const std::string name = entry.path().filename().string();
    std::string contents = entry.path().extension() == ".png" ? pixelChecksum(entry.path()) : readText(entry.path());
    for (std::size_t at = contents.find(work); at != std::string::npos; at = contents.find(work, at)) {
      contents.replace(at, work.size(), "$WORK");
    }
    files[name] = contents;
  }
  return files;
}

fs::path goldenDir(const std::string& name) { return fs::path(STARCAL_GOLDEN_DIR) / name; }

void recordOrCompare(const fs::path& produced, const std::string& name) {
  const auto now = outputsOf(produced, produced.parent_path().string());
  ASSERT_FALSE(now.empty()) << produced;
  const fs::path golden = goldenDir(name);
  if (const char* record = std::getenv("STARCAL_RECORD_GOLDEN"); record && std::string(record) == "1") {
    fs::remove_all(golden);
    fs::create_directories(golden);
    for (const auto& [file, contents] : now) {
      std::ofstream(golden / (file + (fs::path(file).extension() == ".png" ? ".checksum" : "")), std::ios::binary) << contents;
    }
    GTEST_SKIP() << "recorded " << golden;
  }
  ASSERT_TRUE(fs::is_directory(golden)) << golden << " missing: record it with STARCAL_RECORD_GOLDEN=1";
  std::set<std::string> names;
  for (const auto& [file, contents] : now) names.insert(file);
  for (const auto& entry : fs::directory_iterator(golden)) {
    std::string file = entry.path().filename().string();
    if (entry.path().extension() == ".checksum") file = entry.path().stem().string();
    names.insert(file);
  }
  for (const auto& file : names) {
    const fs::path recorded_path = golden / (file + (fs::path(file).extension() == ".png" ? ".checksum" : ""));
    ASSERT_TRUE(fs::exists(recorded_path)) << file << " is written now but was not recorded";
    ASSERT_TRUE(now.count(file)) << file << " was recorded but is not written now";
    const std::string recorded = readText(recorded_path);
    std::vector<std::string> differences;
    if (fs::path(file).extension() == ".json") {
      compareJson(Json::parse(recorded), Json::parse(now.at(file)), file, differences);
    } else if (fs::path(file).extension() == ".png") {
      if (recorded != now.at(file)) differences.push_back(file + ": pixels differ");
    } else {
      compareText(recorded, now.at(file), file, differences);
    }
    for (const auto& difference : differences) ADD_FAILURE() << name << ": " << difference;
  }
}

class GoldenOutputs : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("starcal_golden_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    // No pattern cache from another build: every database is built here.
    ::setenv("STARCAL_CACHE_DIR", (dir_ / "cache").c_str(), 1);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(GoldenOutputs, RenderedRunAndTheSameFramesFromImagesMatchTheRecordedOutputs) {
  ASSERT_EQ(runStarcal("run --frames 4 --seed 5 --quiet --out " + (dir_ / "run").string()), 0);
  recordOrCompare(dir_ / "run", "run_frames4_seed5");
  fs::create_directories(dir_ / "images");
  for (int i = 0; i < 4; ++i) {
    const std::string name = "frame_000" + std::to_string(i) + ".png";
    fs::copy_file(dir_ / "run" / name, dir_ / "images" / name);
  }
  ASSERT_EQ(runStarcal("run --from-images " + (dir_ / "images").string() + " --sensor " + assetPath("sensors/he2016.json") +
                       " --quiet --out " + (dir_ / "from_images").string()),
            0);
  recordOrCompare(dir_ / "from_images", "run_from_images");
}

TEST_F(GoldenOutputs, He2016ExperimentMatchesTheRecordedTable) {
  ASSERT_EQ(runStarcal("experiment he2016 --frames 8 --seeds 2 --out " + (dir_ / "experiment").string()), 0);
  recordOrCompare(dir_ / "experiment", "experiment_he2016_frames8_seeds2");
}

}  // namespace
}  // namespace starcal
