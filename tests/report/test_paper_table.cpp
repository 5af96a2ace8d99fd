// What the experiment writes of the paper's own computation: paper.md says why a case is not
// determined, prints the ratios beside the paper's 5 and 10 times, and the curve marks the
// paper's three numbers.
#include <gtest/gtest.h>

#include "starcal/json_io.hpp"
#include "starcal/report.hpp"

namespace starcal {
namespace {

PerFrameAverage determinedFrames(double mean_focal_mm, int frames) {
  PerFrameAverage a;
  a.frames = a.determined = frames;
  a.mean_focal_mm = mean_focal_mm;
  a.mean_stars = a.fewest_stars = a.most_stars = 12;
  return a;
}

// One variant with case 1 undetermined, one with every case and a three-band curve.
PaperTable2Reproduction twoVariants() {
  PaperTable2Reproduction r;
  r.options.frames = 10;
  r.options.seeds = 2;
  r.true_df_mm = 0.87;
  PaperVariantResult bright;
  bright.name = "A: bright";
  PerFrameAverage none;
  none.frames = 10;
  none.reason = "degenerate geometry, the selection holds only 2 distinct stars";
  bright.cases.push_back({StarSelection::kCase1, PerFrameFit::kPaperFocal, {none, none}, {}, 0.8816, 0.0116});
  PaperVariantResult faint;
  faint.name = "A deep: faint";
  faint.cases.push_back({StarSelection::kCase1, PerFrameFit::kPaperFocal, {determinedFrames(44.44, 10)}, {1, 0.01, 0.0}, 0.8816, 0.0116});
  faint.ratios.push_back({PerFrameFit::kPaperFocal, StarSelection::kCase2, {2, 2.32, 0.10}, 5.0, 0.0561 / 0.0116});
  for (int band = 0; band < 3; ++band) {
    faint.bands.push_back({double(band), band + 1.0, PerFrameFit::kPaperFocalAndPrincipalPoint,
                           {determinedFrames(44.43 + 0.05 * (band + 1), 10)}, {1, 0.05 * (band + 1), 0.0}});
  }
  faint.paper_points.push_back({StarSelection::kCase3, PerFrameFit::kPaperFocalAndPrincipalPoint, 0.1224, 1.0, 2.0, 0.10, 2.3});
  r.variants = {bright, faint};
  return r;
}

TEST(PaperTableMarkdown, SaysWhyACaseIsNotDeterminedAndPrintsTheRatiosBesideThePapers) {
  const std::string md = he2016PaperMarkdown(twoVariants(), loadSensor(assetPath("sensors/he2016.json")));
  EXPECT_NE(md.find("0 of 20 | not determined"), std::string::npos) << md;
  EXPECT_NE(md.find("only 2 distinct stars"), std::string::npos);
  EXPECT_NE(md.find("| case 2 / case 1 | 2.32 ± 0.10 (2 seeds) | about 5 | 4.84 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| 1-2 | +0.1000 | 2.30 deg |"), std::string::npos) << md;
}

TEST(PaperTableCurve, MarksThePapersNumbersWhereTheCurveReachesThem) {
  const std::string svg = he2016BandCurveSvg(twoVariants());
  EXPECT_NE(svg.find("<svg"), std::string::npos);
  EXPECT_NE(svg.find("the paper's Table 2"), std::string::npos) << svg;
  EXPECT_NE(svg.find("where the paper (f, cx, cy) curve reaches them"), std::string::npos);
  const std::string html = he2016ExperimentHtml(he2016PaperMarkdown(twoVariants(), loadSensor(assetPath("sensors/he2016.json"))), svg);
  EXPECT_NE(html.find("<h2>The curve behind the table"), std::string::npos);
  EXPECT_LT(html.find("<h2>The curve behind the table"), html.find("<svg"));  // drawn under its heading
}

}  // namespace
}  // namespace starcal
