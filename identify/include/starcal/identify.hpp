#pragma once
// The identify stage: lost-in-space star identification for a camera that is not calibrated.
//
// Patterns of four stars are matched by the five ratios of their sorted inter-star angles
// (scale-free, so an unknown focal length of several % does not matter), then every hypothesis
// is verified by fitting attitude, focal length and radial distortion to it and predicting where
// the other catalog stars must fall. A frame is solved only when the fitted camera is plausible
// and more predictions are found than chance could explain.
#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "starcal/catalog.hpp"
#include "starcal/deep_catalog.hpp"
#include "starcal/sensor.hpp"
#include "starcal/types.hpp"

namespace starcal {

// The largest pattern edge, as a fraction of the field width: the database stores patterns up to
// kDatabasePatternEdgeOfField, the identifier forms image patterns up to kImagePatternEdgeOfField
// of the nominal field. The database's reach must exceed the identifier's: its field is the
// nominal one rounded to a 2 % grid (up to 1 % narrower), and within the focal tolerance a
// pattern measured at 0.75 of the nominal field may span up to 0.8 of the database's
// (0.8 / 0.75 = 1.067: 6.7 % of margin; wider guesses go to the tolerance's extreme databases).
inline constexpr double kDatabasePatternEdgeOfField = 0.8;
inline constexpr double kImagePatternEdgeOfField = 0.75;
static_assert(kDatabasePatternEdgeOfField > kImagePatternEdgeOfField * 1.05,
              "the database must hold every pattern the identifier can form, with margin");
// The field the patterns are sized to: a pinhole camera's own; a fisheye's up to 60 deg, and its
// pattern spots within 45 deg of the principal point. Far from it a fisheye's angles are the
// least certain before the calibration: a principal point 10 px off moves a 180 deg fisheye's
// angles across the azimuth by 2 % at 90 deg from it, 0.8 % at 45 deg (as much as its unknown
// distortion), and any 60 deg part of the sky holds enough pattern stars.
inline constexpr double kFisheyePatternFieldDeg = 60.0;
double patternFieldDeg(const CameraModel& nominal);
// The deep catalog's databases (narrow fields) make each pattern star's patterns with its nearest
// pattern neighbours only: all of the 25 within reach give a 2 deg field's database of the whole
// sky gigabytes, the nearest few tens of MB. The bundled catalog's make them with all.
inline constexpr int kDeepCatalogPatternNeighbours = 6;
// Their closest pattern pairs, as a fraction of the field: the bundled catalog's fixed 0.2 deg (and
// the identifier's 0.5 deg) would leave a 2 deg field almost no patterns.
inline constexpr double kDeepDatabaseMinEdgeOfField = 0.01;
inline constexpr double kDeepImageMinEdgeOfField = 0.025;
int patternNeighboursFor(const StarCatalog& catalog);  // 0: all

struct PatternDatabaseOptions {
  double max_magnitude = 6.5;        // catalog stars that may form patterns
  double density_radius_deg = 10.0;  // keep at most density_count stars (brightest) ...
  int density_count = 10;            // ... within this radius of any kept star
  double max_edge_deg = 16.0;        // largest inter-star angle within a pattern
  double ratio_tolerance = 0.02;     // edge-ratio tolerance the bins are sized for
  int nearest_neighbours = 0;        // > 0: a star's patterns use only its nearest pattern stars
  double min_edge_deg = 0.2;         // closer pairs give unstable ratios
};

// Database settings for a camera's field of view (the defaults above are those of a 20 deg
// field). Patterns span up to kDatabasePatternEdgeOfField of the field width, and the sky is thinned to about ten
// pattern stars per half-width radius, so that any field holds about ten of them whatever its
// size and every star has the same number of pattern neighbours (the database grows as 1/FOV^2
// until the catalog runs out of stars).
// Patterns are made of the catalog's stars to catalogDepthFor(catalog, field): V 6.5 for the
// bundled catalog, deeper for narrow fields of the deep one.
PatternDatabaseOptions patternOptionsFor(const CameraModel& nominal, const StarCatalog& catalog);

class PatternDatabase {
 public:
  static PatternDatabase build(const StarCatalog& catalog, const PatternDatabaseOptions& options);

  struct Pattern {
    std::array<std::uint32_t, 4> stars;  // catalog indices, ascending
  };
  // Patterns whose edge ratios lie within the tolerance of `ratios`, in the database's order.
  void lookup(const std::array<double, 5>& ratios, std::vector<std::uint32_t>& out) const;
  Pattern pattern(std::uint32_t index) const;
  std::size_t size() const { return count_; }
  std::size_t memoryBytes() const;  // as held in memory (the file's payload and the stars' directions)
  std::size_t fileBytes() const;    // as its cache file
  const PatternDatabaseOptions& options() const { return options_; }
  // Stars taking part in patterns, and their mean number in a field of `area_sq_deg`.
  int patternStarCount() const { return pattern_stars_; }

  // The database as a versioned binary file, keyed by the catalog's contents and the options.
  // load() gives nothing for a missing, truncated, corrupt, older-version or other-key file:
  // such a file is never trusted, the caller rebuilds.
  void save(const std::string& path, const StarCatalog& catalog) const;
  static std::optional<PatternDatabase> load(const std::string& path, const StarCatalog& catalog,
                                             const PatternDatabaseOptions& options);
  // <cache_dir>/patterns-<key>.bin: the file for this catalog and these options.
  static std::string cacheFileName(const StarCatalog& catalog, const PatternDatabaseOptions& options);

 private:
  PatternDatabaseOptions options_;
  double bin_width_ = 0.04;
  int pattern_stars_ = 0;
  std::size_t count_ = 0;
  // The patterns, packed (docs/formats.md): which bucket of edge-ratio bins each lies in, its
  // stars, and which half of each bin each ratio lies in. The ratios themselves are measured
  // again on the stars' directions when a lookup needs them (storing them tripled the files).
  // Held in a database just built, or in the mapped pages of a cache file (loading copies nothing).
  struct Storage;
  std::shared_ptr<const Storage> storage_;
};

// Loads the database for these options from cache_dir, or builds it and stores it there (when
// cache_dir is empty or not writable the database is only built). `loaded` tells which.
PatternDatabase cachedPatternDatabase(const StarCatalog& catalog, const PatternDatabaseOptions& options,
                                      const std::string& cache_dir, bool* loaded = nullptr);

// The pattern-database cache folder: $STARCAL_CACHE_DIR, else $XDG_CACHE_HOME/starcal, else
// ~/.cache/starcal; empty (no cache) when none of them is set.
std::string defaultPatternCacheDir();

// The shared database levels: cameras whose focal length is kDatabaseLevelStep^k times that of
// a 20 deg field, in pixel widths (focal_px / width_px), so for any pixel count. Every camera's
// nominal field and focal tolerance, and every field search, take the levels' databases, so that
// cameras, focal guesses and searches of any range share them and no camera adds one.
inline constexpr double kDatabaseLevelStep = 1.15;
// Level k's focal length, in pixel widths.
double databaseLevelFocalWidths(int level);
// The level nearest a focal length (in pixel widths), in log steps.
double databaseLevelOf(double focal_widths);
// The narrowest level there is: the first whose own window (kLevelScaleWindow) takes a field of
// kNarrowestIdentifiedFieldDeg. A narrower one would hold only fields identification refuses,
// and would be the largest file of the set.
int narrowestDatabaseLevel();
// The level a focal length (in pixel widths) takes: the nearest, or the narrowest level there is.
int nearestDatabaseLevel(double focal_widths);
// `camera` with its focal length moved to the level it takes.
CameraModel atNearestDatabaseLevel(const CameraModel& camera);

// The narrowest field identification supports (degrees across the width): below it the deep
// catalog (to V 10.5) holds too few stars for patterns and their verification. A camera whose
// widest field within its focal tolerance is narrower is refused before any work.
inline constexpr double kNarrowestIdentifiedFieldDeg = 1.0;
// InputError naming the field, the tolerance and the supported range when `nominal` is too narrow.
void requireIdentifiableField(const CameraModel& nominal, double focal_tolerance);

// The databases for a camera whose field is known to +-tolerance: the level nearest the nominal
// field's first, then
// (built or loaded only when a frame needs them) those of the levels nearest the narrowest and the
// widest field the tolerance allows, so that a guess 10 % off still finds a database thinned for
// about the true field. Safe to share between threads.
class FieldDatabases {
 public:
  FieldDatabases(const StarCatalog& catalog, const CameraModel& nominal, double focal_tolerance, std::string cache_dir);
  FieldDatabases(const FieldDatabases&) = delete;
  FieldDatabases& operator=(const FieldDatabases&) = delete;
  int count() const { return static_cast<int>(options_.size()); }
  const PatternDatabase& at(int index) const;  // builds or loads it on first use

 private:
  const StarCatalog& catalog_;
  std::string cache_dir_;
  std::vector<PatternDatabaseOptions> options_;
  mutable std::vector<std::unique_ptr<PatternDatabase>> databases_;
  mutable std::mutex mutex_;
};

// Sorted six inter-star angles of four unit vectors and the five ratios to the largest.
std::array<double, 6> sortedEdges(const std::array<Eigen::Vector3d, 4>& vectors);

// Which parities a search tries (see IdentifyOptions::parity_search).
enum class ParitySearch { kToldThenMirrored, kToldOnly, kMirroredOnly };

// A frame holding more than this many times brightest_spots point-like spots is dense: its pattern
// spots are spread over kDenseFrameCells x kDenseFrameCells cells of the frame, at most a quarter
// of them from any one cell, so that one bright clump cannot take them all. A usual frame (tens
// of spots) takes its brightest spots wherever they are.
inline constexpr int kDenseFramePatternSpotFactor = 10;
inline constexpr int kDenseFrameCells = 4;

struct IdentifyOptions {
  int brightest_spots = 13;             // patterns are formed from these
  double max_pattern_spot_angle_deg = 180.0;  // ... among the spots this close to the principal point
  double max_pattern_edge_deg = 15.0;   // in the nominal camera's angles
  double min_pattern_edge_deg = 0.5;    // closer pairs make ratios unstable
  double max_focal_scale_error = 0.10;  // accept focal lengths within +-10 % of nominal
  double verify_magnitude = 6.5;        // predicted catalog stars down to this magnitude
  int min_matches = 6;
  double min_match_fraction = 0.3;      // of the predicted stars that must be found
  int max_hypotheses = 1000;            // verification budget per frame
  // Largest probability that the matches of an accepted hypothesis arose by chance (random
  // spots near predicted stars), before multiplying by the hypotheses tried.
  double max_false_match_probability = 1e-9;
  double max_corner_distortion = 0.10;  // |q1 r^2 + ...| at the corner; beyond: not a lens
  // Principal point free in the single-frame fit only when the matches pin it to this many
  // pixels (standard error); otherwise it stays at the nominal value (a frame rarely separates
  // it from the attitude).
  double max_principal_point_error_px = 2.0;
  // A frame that fits no focal length within the tolerance is searched once more, to +-50 %, so
  // that the reason can name the focal length it fits (a search over fields turns this off: its
  // next field tries that focal length anyway).
  bool explain_beyond_tolerance = true;
  // A frame whose patterns are the sky's mirror image (a periscope, a star diagonal, a file
  // flipped left-right) is identified as one, through the camera of the other parity, as
  // astrometry.net solves either parity: by default after the told parity found nothing.
  ParitySearch parity_search = ParitySearch::kToldThenMirrored;
};

// The focal tolerance (fraction) a real camera's nominal focal length is taken to, unless the user
// says otherwise (--focal-tolerance 15, Python's tolerance=0.15): a lens's focal length and pitch
// from its data sheet, or a field of view measured roughly. Rendered frames take kRenderedFocalTolerance.
inline constexpr double kDefaultFocalTolerance = 0.15;

// The narrowest focal tolerance (fraction) a user may give: a focal length known better than 1 %
// is a calibrated camera, which still needs that much room for the lens's distortion.
inline constexpr double kNarrowestFocalTolerance = 0.01;

// The widest focal tolerance (fraction) a user may give: beyond it the pattern database for one
// field no longer covers the field the tolerance allows.
inline constexpr double kWidestFocalTolerance = 0.40;

// Identification settings for a camera: pattern edges up to kImagePatternEdgeOfField of the nominal field width,
// the focal length accepted within `focal_tolerance` (fraction) of nominal, and stars verified to
// the catalog's depth for the field (catalogDepthFor).
IdentifyOptions identifyOptionsFor(const CameraModel& nominal, const StarCatalog& catalog, double focal_tolerance = 0.10);

// Identifies the spots of one frame with the catalog, knowing only the nominal camera.
Identification identifyStars(const SpotList& spots, const CameraModel& nominal, const StarCatalog& catalog,
                             const PatternDatabase& database, const IdentifyOptions& options = {});

// identifyStars with each database of the set in turn until one solves the frame.
Identification identifyStars(const SpotList& spots, const CameraModel& nominal, const StarCatalog& catalog,
                             const FieldDatabases& databases, const IdentifyOptions& options);

// The multiscale search, for a frame whose field is known only to lie in a range: the shared
// database levels of that range searched together, not one after another. Patterns are
// scale-free; the size of a catalog pattern against the image pattern's gives the focal length,
// and each level takes only the focal lengths of its own share of the scale, kLevelScaleWindow
// of its own (the levels are kDatabaseLevelStep apart, so the windows meet with 1 % to spare).
// The levels take turns, the next pattern always the one of the level that has looked at the
// fewest candidates (multiscale.cpp), so the frame is identified as soon as the level of its
// field meets a pattern it holds, and each hypothesis is verified as for a known camera (the same
// chance probability, the same budget per level).
inline constexpr double kLevelScaleWindow = 0.083;
// A frame no level's own window identifies is searched once more, each level then taking the
// focal lengths of its neighbours' whole windows, so that every frame is tried on both levels
// beside its own (with their thinner or denser databases, as a known camera's tolerance ends
// take theirs): a sparse 1.4 deg frame often holds patterns of the wider level's database only,
// a level step and more than its own window away.
inline constexpr double kLevelScaleWindowBeside = (1.0 + kLevelScaleWindow) * kDatabaseLevelStep - 1.0;
static_assert((1.0 + kLevelScaleWindow) * (1.0 + kLevelScaleWindow) > kDatabaseLevelStep * 1.01,
              "the levels' windows must meet, with margin");
// One level as a frame's search uses it: a pinhole camera of the level's focal length at the
// frame's pixel count, the catalog its field takes, that catalog's database for the level, and
// the identification settings of that camera within the level's window.
struct FieldLevel {
  int level = 0;
  CameraModel nominal;
  const StarCatalog* catalog = nullptr;
  const PatternDatabase* database = nullptr;
  IdentifyOptions options;
};
// The settings a level searches with: identifyOptionsFor(nominal, catalog, kLevelScaleWindow),
// with image patterns as large as the level's database holds.
IdentifyOptions levelIdentifyOptions(const CameraModel& level_nominal, const StarCatalog& catalog);
// The levels nearest the focal lengths (in pixel widths) from `shortest` to `longest`, whose
// windows take all of them, shortest focal length (widest field) first.
std::vector<int> databaseLevelsBetween(double shortest_focal_widths, double longest_focal_widths);
// Identifies the frame on all `levels` at once (told parity, or mirrored, as `parity` says:
// kToldThenMirrored searches every level in the told parity before any as a mirror image).
// Solved: nominal_camera and focal_scale are those of the level that identified it.
Identification identifyAcrossLevels(const SpotList& spots, const std::vector<FieldLevel>& levels, ParitySearch parity);

// Tracking: where a frame is expected to look (the frame before it, or a rate-propagated
// attitude) and how far off that may be (degrees, the rotation between the two attitudes).
struct AttitudeHint {
  Attitude attitude;
  double uncertainty_deg = 1.0;
  // The camera the frame before was identified with (its camera_estimate): with it, a hypothesis
  // refits the attitude alone; without, the camera too, as lost in space does.
  std::optional<CameraModel> camera = std::nullopt;
};
inline constexpr double kLargestHintUncertaintyDeg = 30.0;
// A hint is confirmed by this many matched stars at least (lost in space needs min_matches).
inline constexpr int kFewestTrackedMatches = 3;

// Identifies the spots where `hint` says the frame looks: the catalog stars the hinted attitude
// puts on the detector matched to the brightest spots directly (a spot pair and a star pair of
// one angle, within the focal tolerance, give an attitude; one further than the uncertainty from
// the hint is no hypothesis), each hypothesis verified as lost in space verifies it, with the
// same chance probability. Solved, mode "tracking"; else not solved, with the reason: the caller
// falls back to lost in space.
Identification identifyTracking(const SpotList& spots, const CameraModel& nominal, const StarCatalog& catalog,
                                const AttitudeHint& hint, const IdentifyOptions& options);

// Attitude from matched directions (Wahba's problem, SVD): camera = R * inertial.
Eigen::Matrix3d solveWahba(const std::vector<Eigen::Vector3d>& camera_vectors,
                           const std::vector<Eigen::Vector3d>& inertial_vectors,
                           const std::vector<double>& weights = {});

// Where a solved frame looks: "centre RA 83.8403 deg (05h35m21.7s), Dec -5.3011 deg (-05d18m04.0s),
// roll 12.31 deg, 20.610"/px, 24 of 30 predicted stars matched, P(chance) 3.6e-60, residual 0.18 px".
std::string describeSolvedFrame(const Identification& id);

}  // namespace starcal
