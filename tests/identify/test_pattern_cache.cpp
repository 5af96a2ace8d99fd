// The pattern database on disk: a loaded file gives the database that was built, and a file
// that does not belong (other options, damaged, truncated) is never trusted.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <unistd.h>

#include "starcal/identify.hpp"
#include "starcal/json_io.hpp"

namespace starcal {
namespace {

struct CacheFixture : ::testing::Test {
  StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  std::string dir = (std::filesystem::temp_directory_path() / ("starcal-cache-test-" + std::to_string(::getpid()))).string();
  PatternDatabaseOptions options = patternOptionsFor(loadSensor(assetPath("sensors/he2016.json")).nominal, catalog);
  void SetUp() override { std::filesystem::remove_all(dir); }
  void TearDown() override { std::filesystem::remove_all(dir); }
  std::string path() const { return dir + "/" + PatternDatabase::cacheFileName(catalog, options); }
};

TEST(PatternOptions, TwentyDegreeFieldGetsTheDefaultsAndNarrowerFieldsShorterEdges) {
  const Sensor he2016 = loadSensor(assetPath("sensors/he2016.json"));
  const PatternDatabaseOptions wide = patternOptionsFor(he2016.nominal, StarCatalog::load(defaultCatalogPath()));
  EXPECT_DOUBLE_EQ(wide.max_edge_deg, PatternDatabaseOptions{}.max_edge_deg);
  EXPECT_DOUBLE_EQ(wide.density_radius_deg, PatternDatabaseOptions{}.density_radius_deg);
  const CameraModel narrow = sensorFromFieldOfView(512, 512, 10.0, "test").nominal;
  EXPECT_NEAR(patternOptionsFor(narrow, StarCatalog::load(defaultCatalogPath())).max_edge_deg, 8.0, 0.2);
  EXPECT_NEAR(fieldOfView(narrow).width_deg, 10.0, 1e-9);
}

TEST_F(CacheFixture, BuildStoresAndTheSecondCallLoadsTheSameDatabase) {
  bool loaded = true;
  const PatternDatabase built = cachedPatternDatabase(catalog, options, dir, &loaded);
  EXPECT_FALSE(loaded);
  ASSERT_TRUE(std::filesystem::exists(path()));
  const PatternDatabase again = cachedPatternDatabase(catalog, options, dir, &loaded);
  EXPECT_TRUE(loaded);
  ASSERT_EQ(again.size(), built.size());
  EXPECT_EQ(again.patternStarCount(), built.patternStarCount());
  std::vector<std::uint32_t> a, b;
  for (const std::array<double, 5>& ratios : {std::array<double, 5>{0.3, 0.45, 0.6, 0.7, 0.9},
                                              std::array<double, 5>{0.2, 0.5, 0.55, 0.8, 0.95}}) {
    built.lookup(ratios, a);
    again.lookup(ratios, b);
    EXPECT_EQ(a, b);
    EXPECT_FALSE(a.empty());
  }
}

TEST_F(CacheFixture, DamagedTruncatedOrForeignFilesAreRebuiltNotTrusted) {
  const PatternDatabase built = cachedPatternDatabase(catalog, options, dir);
  const auto size = std::filesystem::file_size(path());
  {  // one flipped byte in the middle of the patterns
    std::fstream file(path(), std::ios::in | std::ios::out | std::ios::binary);
    file.seekp(static_cast<std::streamoff>(size / 2));
    char c = 0;
    file.read(&c, 1);
    file.seekp(static_cast<std::streamoff>(size / 2));
    c = static_cast<char>(c ^ 0x5a);
    file.write(&c, 1);
  }
  EXPECT_FALSE(PatternDatabase::load(path(), catalog, options).has_value());
  built.save(path(), catalog);
  std::filesystem::resize_file(path(), size - 7);
  EXPECT_FALSE(PatternDatabase::load(path(), catalog, options).has_value());
  built.save(path(), catalog);
  PatternDatabaseOptions other = options;
  other.max_edge_deg += 1.0;
  EXPECT_FALSE(PatternDatabase::load(path(), catalog, other).has_value());
  EXPECT_TRUE(PatternDatabase::load(path(), catalog, options).has_value());
  bool loaded = true;
  cachedPatternDatabase(catalog, other, dir, &loaded);
  EXPECT_FALSE(loaded);
}

}  // namespace
}  // namespace starcal
