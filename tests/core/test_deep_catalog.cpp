// The deep catalog (Hipparcos + Tycho-2 from Debian's stellarium-data), the choice of catalog by
// field, star ids that name their catalogue, and proper motion to an epoch.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>

#include "scratch_folder.hpp"
#include "starcal/cache_folder.hpp"
#include "starcal/deep_catalog.hpp"
#include "starcal/error.hpp"
#include "starcal/json_io.hpp"
#include "starcal/sensor.hpp"

namespace starcal {
namespace {

const testing_support::ScratchFolder& scratch() {
  static const testing_support::ScratchFolder folder("starcal_deep_catalog_test");
  return folder;
}

const StarCatalog& deep() {
  static const StarCatalog catalog = loadDeepCatalog((scratch().path() / "cache").string());
  return catalog;
}

double separationArcsec(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * kRadToArcsec;
}

TEST(DeepCatalog, HoldsHipparcosAndTychoStarsToMagnitudeTenAndAHalf) {
  const StarCatalog& catalog = deep();
  EXPECT_GT(catalog.stars().size(), 550000u);
  EXPECT_LE(catalog.faintestMagnitude(), 10.5);
  EXPECT_DOUBLE_EQ(catalog.completeToMagnitude(), kDeepCatalogDepth);
  // Sirius is HIP 32349; the BSC puts it at (101.2875, -16.7161), rounded to 0.0015 deg in RA.
  const int sirius = catalog.indexOf({Catalogue::kHIP, 32349});
  ASSERT_GE(sirius, 0);
  EXPECT_NEAR(catalog.stars()[sirius].vmag, -1.45, 0.06);
  EXPECT_LT(separationArcsec(catalog.stars()[sirius].unit, unitVectorFromRaDec(101.2875, -16.7161)), 6.0);
  // Sirius moves 1.2"/yr to the south-west (Hipparcos: -546, -1223 mas/yr).
  EXPECT_NEAR(catalog.stars()[sirius].pm_ra_mas_per_year, -546.0, 5.0);
  EXPECT_NEAR(catalog.stars()[sirius].pm_dec_mas_per_year, -1223.0, 5.0);
}

TEST(DeepCatalog, EveryIdNamesOneStar) {
  std::set<StarId> seen;
  for (const auto& star : deep().stars()) EXPECT_TRUE(seen.insert(star.id).second) << toString(star.id);
}

TEST(DeepCatalog, TheCacheGivesTheSameStarsAndADamagedCacheIsRebuilt) {
  const std::string cache = (scratch().path() / "cache-damaged").string();
  const StarCatalog first = loadDeepCatalog(cache);
  std::string file;
  for (const auto& entry : std::filesystem::directory_iterator(cache)) file = entry.path().string();
  ASSERT_NE(file.find("deep-catalog-"), std::string::npos);
  const StarCatalog cached = loadDeepCatalog(cache);
  ASSERT_EQ(cached.stars().size(), first.stars().size());
  for (std::size_t i = 0; i < first.stars().size(); i += 997) {
    EXPECT_EQ(cached.stars()[i].id, first.stars()[i].id);
    EXPECT_EQ(cached.stars()[i].ra_deg, first.stars()[i].ra_deg);
    EXPECT_EQ(cached.stars()[i].vmag, first.stars()[i].vmag);
  }
  {  // one flipped byte in the middle of the stars
    std::fstream damage(file, std::ios::in | std::ios::out | std::ios::binary);
    damage.seekp(static_cast<std::streamoff>(std::filesystem::file_size(file) / 2));
    damage.put('\x5a');
  }
  const StarCatalog rebuilt = loadDeepCatalog(cache);
  EXPECT_EQ(rebuilt.stars().size(), first.stars().size());
  EXPECT_EQ(rebuilt.stars()[first.stars().size() / 2].ra_deg, first.stars()[first.stars().size() / 2].ra_deg);
}

TEST(DeepCatalog, MissingStellariumFilesAreNamedWithHowToInstallThem) {
  try {
    loadDeepCatalog("", (scratch().path() / "no-such-folder").string());
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("apt-get install stellarium-data"), std::string::npos) << error.what();
  }
}

TEST(CatalogChoice, TheBundledCatalogForFieldsItFillsTheDeepOneForNarrower) {
  const StarCatalog bundled = StarCatalog::load(defaultCatalogPath());
  const Sensor he2016 = loadSensor(assetPath("sensors/he2016.json"));
  const Sensor narrow8 = loadSensor(assetPath("sensors/narrow8.json"));
  const Sensor narrow4 = loadSensor(assetPath("sensors/narrow4.json"));
  EXPECT_TRUE(bundledCatalogFills(bundled, he2016.nominal));
  EXPECT_TRUE(bundledCatalogFills(bundled, narrow8.nominal));
  EXPECT_FALSE(bundledCatalogFills(bundled, narrow4.nominal));
  EXPECT_EQ(resolvedCatalogChoice(kAutomaticCatalog, he2016.nominal), defaultCatalogPath());
  EXPECT_EQ(resolvedCatalogChoice(kAutomaticCatalog, narrow4.nominal), kDeepCatalog);
  EXPECT_EQ(resolvedCatalogChoice(kBundledCatalog, narrow4.nominal), defaultCatalogPath());  // forced
  // The bundled catalog is used to V 6.5 whatever the field; the deep one deeper the narrower.
  EXPECT_DOUBLE_EQ(catalogDepthFor(bundled, narrow4.nominal), 6.5);
  const double four_degrees = catalogDepthFor(deep(), narrow4.nominal);
  const double two_degrees = catalogDepthFor(deep(), loadSensor(assetPath("sensors/narrow2.json")).nominal);
  EXPECT_GT(four_degrees, 7.5);
  EXPECT_GT(two_degrees, four_degrees);
  EXPECT_LE(two_degrees, kDeepCatalogDepth);
  EXPECT_GE(catalogStarsPerField(deep(), narrow4.nominal, four_degrees), 30.0);
}

TEST(BundledCatalog, EveryHrStarWithAHipparcosNumberGetsItsHipparcosProperMotion) {
  const StarCatalog plain = StarCatalog::load(defaultCatalogPath());
  const StarCatalog bundled = loadBundledCatalog((scratch().path() / "cache-bsc").string());
  ASSERT_EQ(bundled.stars().size(), plain.stars().size());
  EXPECT_TRUE(bundled.hasProperMotions());
  // Only the motions are added: the same stars at the same J2000.0 positions, so the pattern
  // databases are shared with the catalog as it was.
  EXPECT_EQ(bundled.contentsChecksum(), plain.contentsChecksum());
  EXPECT_EQ(bundled.description(), "BSC");
  int moving = 0;
  for (const auto& star : bundled.stars()) moving += star.pm_ra_mas_per_year != 0.0 || star.pm_dec_mas_per_year != 0.0;
  EXPECT_GT(moving, 9000);  // 9 031 HR numbers have a HIP one in cross-id.dat
  EXPECT_NE(bundled.properMotionSource().find("Hipparcos"), std::string::npos) << bundled.properMotionSource();
  // Sirius (HR 2491) matches the deep catalog's Hipparcos record, HIP 32349.
  const CatalogStar& sirius = bundled.stars()[bundled.indexOf({Catalogue::kHR, 2491})];
  const CatalogStar& hip = deep().stars()[deep().indexOf({Catalogue::kHIP, 32349})];
  EXPECT_NEAR(sirius.pm_ra_mas_per_year, hip.pm_ra_mas_per_year, 0.1);
  EXPECT_NEAR(sirius.pm_dec_mas_per_year, hip.pm_dec_mas_per_year, 0.1);
  // The converted motions are cached, and the cached ones are the same.
  const StarCatalog again = loadBundledCatalog((scratch().path() / "cache-bsc").string());
  EXPECT_EQ(again.stars()[again.indexOf({Catalogue::kHR, 2491})].pm_dec_mas_per_year, sirius.pm_dec_mas_per_year);
  bool cached = false;
  for (const auto& entry : std::filesystem::directory_iterator(scratch().path() / "cache-bsc")) {
    const std::string name = entry.path().filename().string();
    cached = cached || (name.rfind("bsc-motions-", 0) == 0 && isStarcalCacheFile(name));  // listed and evicted as starcal's
  }
  EXPECT_TRUE(cached);
}

TEST(BundledCatalog, WithoutStellariumTheStarsStayAtJ2000AndTheCatalogSaysWhy) {
  const StarCatalog bundled = loadBundledCatalog("", (scratch().path() / "no-such-folder").string());
  EXPECT_FALSE(bundled.hasProperMotions());
  EXPECT_NE(bundled.properMotionSource().find("stellarium-data"), std::string::npos) << bundled.properMotionSource();
  EXPECT_NE(bundled.properMotionSource().find("J2000.0"), std::string::npos);
}

TEST(BundledCatalog, EveryDoorThatNamesTheBundledCatalogGetsItsMotions) {
  const Sensor he2016 = loadSensor(assetPath("sensors/he2016.json"));
  const std::string cache = (scratch().path() / "cache-doors").string();
  for (const std::string& choice : {std::string(kAutomaticCatalog), std::string(kBundledCatalog), defaultCatalogPath()}) {
    EXPECT_TRUE(catalogFor(choice, he2016.nominal, cache).hasProperMotions()) << choice;
    EXPECT_TRUE(CatalogShelf(choice, cache).forCamera(he2016.nominal).hasProperMotions()) << choice;
  }
}

TEST(StarIds, NameTheirCatalogueInFilesAndOldFilesReadAsHr) {
  Identification id;
  id.width_px = id.height_px = 100;
  id.matches = {{0, hrStar(2491), 10.0, 10.0}, {1, {Catalogue::kHIP, 32349}, 20.0, 20.0},
                {2, {Catalogue::kStellarium, 3 * kStellariumLevelStride + 120456}, 30.0, 30.0}};
  const Json json = toJson(id);
  EXPECT_FALSE(json["matches"][0].contains("catalog"));  // HR files read and write as before
  EXPECT_EQ(json["matches"][1]["catalog"], "HIP");
  EXPECT_EQ(json["matches"][2]["catalog"], "STL");
  const Identification back = identificationFromJson(json, "ids.json");
  ASSERT_EQ(back.matches.size(), 3u);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(back.matches[i].catalog_id, id.matches[i].catalog_id);
  EXPECT_EQ(toString(back.matches[0].catalog_id), "HR 2491");
  EXPECT_EQ(toString(back.matches[1].catalog_id), "HIP 32349");
  EXPECT_EQ(toString(back.matches[2].catalog_id), "STL 3-120456");

  Json unknown = json;
  unknown["matches"][1]["catalog"] = "TYC";
  try {
    identificationFromJson(unknown, "ids.json");
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("ids.json"), std::string::npos);
    EXPECT_NE(std::string(error.what()).find("catalog"), std::string::npos);
  }
}

TEST(ProperMotion, MovesEachStarAlongItsMotionToTheEpoch) {
  const StarCatalog& catalog = deep();
  const int sirius = catalog.indexOf({Catalogue::kHIP, 32349});
  const StarCatalog in_2026 = catalog.atEpoch(2026.0);
  EXPECT_DOUBLE_EQ(in_2026.epochYear(), 2026.0);
  // 26 years of 1.34"/yr: 34.8".
  const double moved = separationArcsec(catalog.stars()[sirius].unit, in_2026.stars()[sirius].unit);
  EXPECT_NEAR(moved, 26.0 * std::hypot(-0.546, -1.223), 0.5);
  // South: the declination falls.
  EXPECT_LT(in_2026.stars()[sirius].unit.z(), catalog.stars()[sirius].unit.z());
  // The J2000 values stay, so pattern databases are shared by every epoch.
  EXPECT_EQ(in_2026.stars()[sirius].ra_deg, catalog.stars()[sirius].ra_deg);
  // A star without motion does not move.
  const StarCatalog bundled = StarCatalog::load(defaultCatalogPath());
  const StarCatalog bundled_2026 = bundled.atEpoch(2026.0);
  EXPECT_EQ(bundled_2026.stars()[100].unit, bundled.stars()[100].unit);
}

TEST(CacheFolder, TheOldestOfStarcalsFilesGoBeyondTheLimitAndNothingElse) {
  const std::filesystem::path dir = scratch().path() / "limit";
  std::filesystem::create_directories(dir);
  auto write = [&](const std::string& name, std::size_t bytes, int hours_old) {
    std::ofstream(dir / name, std::ios::binary) << std::string(bytes, 'x');
    std::filesystem::last_write_time(dir / name, std::filesystem::file_time_type::clock::now() - std::chrono::hours(hours_old));
  };
  write("patterns-v4-old.bin", 1000, 30);
  write("patterns-v4-middle.bin", 1000, 20);
  write("deep-catalog-v2-new.bin", 1000, 10);
  write("patterns-v4-just-written.bin", 1000, 40);  // oldest by time, but the one being used
  write("notes.txt", 5000, 50);                     // not starcal's
  ASSERT_EQ(cacheEntries(dir.string()).size(), 4u);
  evictOldestBeyond(dir.string(), 2500, (dir / "patterns-v4-just-written.bin").string());
  EXPECT_FALSE(std::filesystem::exists(dir / "patterns-v4-old.bin"));
  EXPECT_FALSE(std::filesystem::exists(dir / "patterns-v4-middle.bin"));
  EXPECT_TRUE(std::filesystem::exists(dir / "deep-catalog-v2-new.bin"));
  EXPECT_TRUE(std::filesystem::exists(dir / "patterns-v4-just-written.bin"));
  EXPECT_TRUE(std::filesystem::exists(dir / "notes.txt"));
  EXPECT_EQ(clearCache(dir.string()), 2);
  EXPECT_TRUE(cacheEntries(dir.string()).empty());
  EXPECT_TRUE(std::filesystem::exists(dir / "notes.txt"));
}

TEST(CacheFolder, ALimitFromTheEnvironmentOutsideZeroToAPetabyteIsRefusedNamingTheVariable) {
  for (const char* text : {"1e30", "inf", "1e14", "-1", "nan", "lots", "5MB"}) {
    ::setenv("STARCAL_CACHE_LIMIT_MB", text, 1);
    try {
      cacheLimitBytes();
      ADD_FAILURE() << text << " was taken as a limit";
    } catch (const UsageError& error) {
      EXPECT_NE(std::string(error.what()).find(std::string("STARCAL_CACHE_LIMIT_MB: '") + text + "' is not a number of megabytes from 0 to 1e9"),
                std::string::npos) << error.what();
    }
  }
  ::setenv("STARCAL_CACHE_LIMIT_MB", "1e9", 1);
  EXPECT_EQ(cacheLimitBytes(), 1000000000000000ull);
  ::setenv("STARCAL_CACHE_LIMIT_MB", "0", 1);
  EXPECT_EQ(cacheLimitBytes(), 0u);
  ::unsetenv("STARCAL_CACHE_LIMIT_MB");
  EXPECT_EQ(cacheLimitBytes(), 512000000u);
}

TEST(CacheFolder, AFileThisProcessWroteOrMappedIsNeverEvicted) {
  const std::filesystem::path dir = scratch().path() / "in-use";
  std::filesystem::create_directories(dir);
  for (const char* name : {"patterns-v6-mapped.bin", "patterns-v6-written.bin", "patterns-v6-unused.bin"}) {
    std::ofstream(dir / name, std::ios::binary) << std::string(1000, 'x');
  }
  keepWhileRunning((dir / "patterns-v6-mapped.bin").string());
  evictOldestBeyond(dir.string(), 0, (dir / "patterns-v6-written.bin").string());
  evictOldestBeyond(dir.string(), 0, (dir / "patterns-v6-other.bin").string());  // a later write: the earlier stays
  EXPECT_TRUE(std::filesystem::exists(dir / "patterns-v6-mapped.bin"));
  EXPECT_TRUE(std::filesystem::exists(dir / "patterns-v6-written.bin"));
  EXPECT_FALSE(std::filesystem::exists(dir / "patterns-v6-unused.bin"));
}

}  // namespace
}  // namespace starcal
