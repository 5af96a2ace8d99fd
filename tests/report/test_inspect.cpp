// Frame views (`starcal inspect`, the report's frame): sidecars found beside the frame or given,
// distortion arrows from a solved identification alone, labels that never overlap, a legend.
#include <gtest/gtest.h>

#include <filesystem>
#include <unistd.h>

#include "starcal/catalog.hpp"
#include "starcal/detect.hpp"
#include "starcal/error.hpp"
#include "starcal/files.hpp"
#include "starcal/identify.hpp"
#include "starcal/inspect.hpp"
#include "starcal/json_io.hpp"
#include "starcal/render.hpp"
#include "starcal/sensor.hpp"

namespace starcal {
namespace {

namespace fs = std::filesystem;

// One rendered, detected and identified frame written as a run would write it.
class Inspect : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("starcal_inspect_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_ / "elsewhere");
    const Sensor sensor = loadSensor(assetPath("sensors/he2016.json"));
    const StarCatalog catalog = StarCatalog::load(defaultCatalogPath());
    RenderedFrame frame = renderFrame(sensor, catalog, {120.0, 20.0, 0.0}, 5);
    writeImage16(path("frame.png"), frame.width, frame.height, frame.adu);
    const SpotList spots = detectSpots(countsFromFrame(frame), detectOptionsFor(sensor));
    const FieldDatabases databases(catalog, sensor.nominal, 0.10, "");
    Identification id = identifyStars(spots, sensor.nominal, catalog, databases, identifyOptionsFor(sensor.nominal, catalog));
    ASSERT_TRUE(id.solved) << id.reason;
    writeJsonFile(path("elsewhere/frame.spots.json"), toJson(spots));
    writeJsonFile(path("elsewhere/frame.id.json"), toJson(id));
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  InspectRequest request() const {
    InspectRequest r;
    r.frame = path("frame.png");
    r.catalog = defaultCatalogPath();
    return r;
  }
  fs::path dir_;
};

TEST_F(Inspect, WithoutSidecarsBesideTheFrameItSaysTheViewShowsTheImageOnly) {
  const Inspection inspection = inspectFrame(request());
  EXPECT_FALSE(inspection.has_overlay);
  EXPECT_EQ(inspection.legend, "the image only");
}

TEST_F(Inspect, SidecarsGivenFromAnotherFolderAreDrawnAndNamedInTheLegend) {
  InspectRequest r = request();
  r.spots = path("elsewhere/frame.spots.json");
  r.id = path("elsewhere/frame.id.json");
  const Inspection inspection = inspectFrame(r);
  EXPECT_TRUE(inspection.has_overlay);
  EXPECT_NE(inspection.legend.find("detected spot"), std::string::npos) << inspection.legend;
  EXPECT_NE(inspection.legend.find("identified star"), std::string::npos) << inspection.legend;
  EXPECT_EQ(inspection.view.cols, 1024);
}

TEST_F(Inspect, DistortionArrowsComeFromASolvedIdentificationWithoutTruth) {
  InspectRequest r = request();
  r.id = path("elsewhere/frame.id.json");
  r.distortion_arrows = true;
  EXPECT_NE(inspectFrame(r).legend.find("distortion"), std::string::npos);
  InspectRequest bare = request();
  bare.distortion_arrows = true;
  EXPECT_THROW(inspectFrame(bare), InputError);
}

TEST_F(Inspect, LabelsNeverOverlapEachOtherOrTheLegendAndStayInsideTheView) {
  const cv::Size view(300, 200);
  const cv::Rect legend(0, 0, 120, 40);
  std::vector<LabelRequest> crowded;
  for (int k = 0; k < 40; ++k) crowded.push_back({"HR " + std::to_string(1000 + k), {20.0 + 7 * k, 30.0 + 4 * (k % 9)}});
  crowded.push_back({"HR 9999 at the corner", {299.0, 199.0}});
  const auto placed = placeLabels(crowded, view, 0.4, {legend});
  int shown = 0;
  for (std::size_t a = 0; a < placed.size(); ++a) {
    if (!placed[a].shown) continue;
    ++shown;
    const cv::Rect& box = placed[a].box;
    EXPECT_TRUE(box.x >= 0 && box.y >= 0 && box.br().x <= view.width && box.br().y <= view.height) << placed[a].text;
    EXPECT_EQ((box & legend).area(), 0) << placed[a].text;
    for (std::size_t b = a + 1; b < placed.size(); ++b) {
      if (placed[b].shown) {
        EXPECT_EQ((box & placed[b].box).area(), 0) << placed[a].text << " / " << placed[b].text;
      }
    }
  }
  EXPECT_GT(shown, 5);                  // crowded labels are thinned, not all dropped
  EXPECT_LT(shown, int(crowded.size()));  // and not all drawn over each other
  EXPECT_TRUE(placed.back().shown);      // the corner label moved inside the view
}

}  // namespace
}  // namespace starcal
