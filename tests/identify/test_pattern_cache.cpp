// The pattern database on disk: a loaded file gives the database that was built, and a file
// that does not belong (other options, damaged, truncated) is never trusted.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <filesystem>
#include <cstring>
#include <fstream>
#include <optional>
#include <random>

#include <unistd.h>

#include "starcal/checksum.hpp"
#include "starcal/identify.hpp"
#include "starcal/json_io.hpp"
#include "starcal/sensor.hpp"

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

// Every pattern whose ratios, measured on its stars as the database was built (atan2 angles,
// rounded to 16 bits), lie within the tolerance of `wanted`: the database's own lookup must give
// exactly these, although it stores no ratios.
std::vector<std::uint32_t> patternsWithinTolerance(const PatternDatabase& database, const StarCatalog& catalog,
                                                   const std::array<double, 5>& wanted) {
  std::vector<std::uint32_t> found;
  for (std::uint32_t i = 0; i < database.size(); ++i) {
    const auto stars = database.pattern(i).stars;
    const auto edges = sortedEdges({catalog.stars()[stars[0]].unit, catalog.stars()[stars[1]].unit,
                                    catalog.stars()[stars[2]].unit, catalog.stars()[stars[3]].unit});
    bool within = true;
    for (int r = 0; r < 5 && within; ++r) {
      const double stored = static_cast<std::uint16_t>(std::lround(edges[r] / edges[5] * 65535.0)) / 65535.0;
      within = std::abs(stored - wanted[r]) <= database.options().ratio_tolerance;
    }
    if (within) found.push_back(i);
  }
  return found;
}

// Queries a little inside and a little outside the tolerance of some of the database's own
// patterns, where a lookup that decides from its coarse data alone would go wrong.
std::vector<std::array<double, 5>> queriesNearTheTolerance(const PatternDatabase& database, const StarCatalog& catalog) {
  std::vector<std::array<double, 5>> queries;
  std::mt19937_64 rng(7);
  const double tolerance = database.options().ratio_tolerance;
  for (int q = 0; q < 6; ++q) {
    const auto stars = database.pattern(static_cast<std::uint32_t>(rng() % database.size())).stars;
    const auto edges = sortedEdges({catalog.stars()[stars[0]].unit, catalog.stars()[stars[1]].unit,
                                    catalog.stars()[stars[2]].unit, catalog.stars()[stars[3]].unit});
    std::array<double, 5> query;
    for (int r = 0; r < 5; ++r) {
      const double side = (rng() % 2 ? 1.0 : -1.0), by = (rng() % 2 ? 1.0 - 1e-5 : 1.0 + 1e-5);
      query[r] = edges[r] / edges[5] + side * by * tolerance * (rng() % 3 == 0 ? 1.0 : 0.3);
    }
    queries.push_back(query);
  }
  return queries;
}

void expectLookupsExact(const PatternDatabase& database, const StarCatalog& catalog) {
  std::vector<std::uint32_t> looked_up;
  for (const auto& query : queriesNearTheTolerance(database, catalog)) {
    database.lookup(query, looked_up);
    std::sort(looked_up.begin(), looked_up.end());
    EXPECT_EQ(looked_up, patternsWithinTolerance(database, catalog, query));
  }
}

TEST(PatternDatabase, LookupsGiveExactlyThePatternsWithinTheTolerance) {
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  // The widest field (the angles' series is least accurate for the longest chords) and a
  // 20 deg one, of any four stars and of nearest neighbours.
  for (double fov_deg : {60.0, 20.0}) {
    PatternDatabaseOptions options = patternOptionsFor(sensorFromFieldOfView(1024, 1024, fov_deg, "test").nominal, catalog);
    expectLookupsExact(PatternDatabase::build(catalog, options), catalog);
    options.nearest_neighbours = 6;
    expectLookupsExact(PatternDatabase::build(catalog, options), catalog);
  }
}

TEST(PatternDatabase, PatternsAreFourDistinctStarsInCatalogOrderAndStoredCompactly) {
  const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
  PatternDatabaseOptions options = patternOptionsFor(loadSensor(assetPath("sensors/he2016.json")).nominal, catalog);
  for (int neighbours : {0, 6}) {
    options.nearest_neighbours = neighbours;
    const PatternDatabase database = PatternDatabase::build(catalog, options);
    ASSERT_GT(database.size(), 10000u);
    for (std::uint32_t i = 0; i < database.size(); ++i) {
      const auto stars = database.pattern(i).stars;
      ASSERT_TRUE(stars[0] < stars[1] && stars[1] < stars[2] && stars[2] < stars[3]) << "pattern " << i;
      ASSERT_LT(stars[3], catalog.stars().size());
    }
    // Version 4 files took 30 bytes a pattern, version 5 up to 8. Beside the patterns, the table of
    // where each bucket of ratio bins begins takes about 240 kB whatever the database's size.
    EXPECT_LT(database.fileBytes(), 5u * database.size() + 300'000u) << neighbours << " neighbours";
  }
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

// A cache file truncated in place (another process rewriting it, a disk filling) while a run
// holds its database once killed the run with SIGBUS at its next lookup: what was loaded must
// stay whole whatever happens to the file afterwards.
TEST_F(CacheFixture, ALoadedDatabaseOutlivesItsFileBeingTruncatedInPlace) {
  const PatternDatabase built = cachedPatternDatabase(catalog, options, dir);
  std::optional<PatternDatabase> loaded = PatternDatabase::load(path(), catalog, options);
  ASSERT_TRUE(loaded.has_value());
  std::filesystem::resize_file(path(), 64);  // in place: the same inode, its pages gone
  std::vector<std::uint32_t> from_file, from_build;
  std::size_t found = 0;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> unit(0.05, 0.95);
  for (int i = 0; i < 2000; ++i) {  // lookups all over the table, touching every part of it
    std::array<double, 5> ratios{};
    for (double& r : ratios) r = unit(rng);
    std::sort(ratios.begin(), ratios.end());
    loaded->lookup(ratios, from_file);
    built.lookup(ratios, from_build);
    ASSERT_EQ(from_file, from_build);
    found += from_file.size();
  }
  EXPECT_GT(found, 0u);
  for (std::uint32_t i = 0; i < loaded->size(); i += 997) EXPECT_EQ(loaded->pattern(i).stars, built.pattern(i).stars);
}

TEST_F(CacheFixture, AFileWhoseChecksumHoldsButWhosePatternsNameNoStarIsRefused) {
  const PatternDatabase built = cachedPatternDatabase(catalog, options, dir);
  std::vector<char> bytes(std::filesystem::file_size(path()));
  std::ifstream(path(), std::ios::binary).read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  // The header: magic (8), version (4), key, count, pattern stars, payload checksum (8 each).
  constexpr std::size_t kChecksumAt = 36, kPayloadAt = 44;
  // Ones over the middle of the payload, where the patterns' stars are: positions past the last.
  std::fill_n(bytes.begin() + static_cast<std::ptrdiff_t>(bytes.size() / 2), 64, static_cast<char>(0xff));
  PayloadChecksum checksum;
  checksum.add(bytes.data() + kPayloadAt, bytes.size() - kPayloadAt);
  const std::uint64_t value = checksum.value();
  std::memcpy(bytes.data() + kChecksumAt, &value, sizeof value);
  std::ofstream(path(), std::ios::binary | std::ios::trunc).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  EXPECT_FALSE(PatternDatabase::load(path(), catalog, options).has_value());
}

}  // namespace
}  // namespace starcal
