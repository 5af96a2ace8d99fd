#include <cmath>
#include <cstdio>
#include <sstream>

#include "starcal/attitude.hpp"
#include "starcal/report.hpp"
#include "svg.hpp"

namespace starcal {

std::string he2016TableMarkdown(const std::vector<TableRow>& rows, const Sensor& sensor) {
  std::string md;
  char line[1024];
  std::snprintf(line, sizeof line,
                "# He et al. 2016, Table 2, reproduced through render -> detect -> identify -> calibrate\n\n"
                "True df = %.4f mm (nominal f %.2f mm, true f %.2f mm), true principal point (%.3f, %.3f) mm, "
                "true q1 = %.2e mm^-2. beta_max = %.3f deg (eq. 15, epsilon 0.05 mm).\n"
                "Errors are estimate minus truth; values are means over the seeds, spread is the standard deviation "
                "of the error over seeds; standard errors account for pairs sharing stars (see below).\n\n",
                sensor.truth.focal_mm - sensor.nominal.focal_mm, sensor.nominal.focal_mm, sensor.truth.focal_mm,
                sensor.truth.cx_mm, sensor.truth.cy_mm, sensor.truth.q1,
                betaMaxRad(5e-4, sensor.nominal.focal_mm, 0.05) * kRadToDeg);
  md += line;
  md += "| variant | selection | model | seeds | frames | pairs | est. df (mm) | error (mm) | std. error (mm) | spread (mm) | "
        "cx, cy error (µm) | q1 | rms after (\") | rms, true camera (\") | paper df / accuracy (mm) |\n";
  md += "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : rows) {
    const std::string paper = r.paper_df_mm > 0 ? std::to_string(r.paper_df_mm).substr(0, 6) + " / " +
                                                      std::to_string(r.paper_accuracy_mm).substr(0, 6)
                                                : "-";
    if (!r.determined) {
      std::snprintf(line, sizeof line, "| %s | %s | %s | - | - | - | not determined | - | - | - | - | - | - | - | %s |\n",
                    r.variant.c_str(), r.selection.c_str(), r.model.c_str(), paper.c_str());
      md += line;
      md += "|  | | | | | | *" + r.reason + "* | | | | | | | | |\n";
      continue;
    }
    std::snprintf(line, sizeof line,
                  "| %s | %s | %s | %d | %d | %d | %.4f | %+.5f | %.5f | %.5f | %+.2f, %+.2f | %s | %.2f | %s | %s |\n",
                  r.variant.c_str(), r.selection.c_str(), r.model.c_str(), r.seeds, r.frames, r.pairs, r.df_mm,
                  r.error_mm, r.standard_error_mm, r.spread_mm, r.cx_error_mm * 1e3, r.cy_error_mm * 1e3,
                  r.model == "joint" ? (std::to_string(r.q1 * 1e4).substr(0, 6) + "e-4").c_str() : "(0)",
                  r.rms_after_arcsec,
                  r.rms_true_camera_arcsec > 0 ? std::to_string(r.rms_true_camera_arcsec).substr(0, 5).c_str() : "-",
                  paper.c_str());
    md += line;
  }
  md += "\nStandard errors against the spread over seeds (spread / mean standard error; near 1 when the standard "
        "errors are right):\n\n| variant | selection | model | parameter | mean std. error | spread | ratio |\n"
        "|---|---|---|---|---|---|---|\n";
  for (const auto& r : rows) {
    for (const auto& p : r.parameters) {
      std::snprintf(line, sizeof line, "| %s | %s | %s | %s | %.4g | %.4g | %.2f |\n", r.variant.c_str(), r.selection.c_str(),
                    r.model.c_str(), p.name.c_str(), p.mean_standard_error, p.spread,
                    p.ratio());
      md += line;
    }
  }
  return md;
}

// ---------------------------------------------------------------------------------------------
// The paper's own computation: paper.md, the band curve's SVG and the experiment's report.html.

namespace {

std::string format(const char* pattern, auto... values) {
  char text[512];
  std::snprintf(text, sizeof text, pattern, values...);
  return text;
}

std::string caseLabel(StarSelection selection) {
  switch (selection) {
    case StarSelection::kCase1: return "1) alpha < beta_max";
    case StarSelection::kCase2: return "2) beta_max - gamma <= alpha <= beta_max + gamma";
    case StarSelection::kCase3: return "3) alpha > beta_max";
    case StarSelection::kAll: return "all";
  }
  return "";
}

// Stars per frame, over every frame offered: "3.2 (2-4)", the seeds pooled.
std::string starsText(const std::vector<PerFrameAverage>& per_seed) {
  double mean = 0.0;
  int fewest = 1 << 30, most = 0;
  for (const auto& a : per_seed) {
    mean += a.mean_stars / per_seed.size();
    fewest = std::min(fewest, a.fewest_stars);
    most = std::max(most, a.most_stars);
  }
  return per_seed.empty() ? "-" : format("%.1f (%d-%d)", mean, fewest, most);
}

struct Determined {
  int determined = 0, frames = 0, reduced = 0;
  std::string reason, note;
};
Determined determinedOf(const std::vector<PerFrameAverage>& per_seed) {
  Determined d;
  for (const auto& a : per_seed) {
    d.determined += a.determined;
    d.frames += a.frames;
    d.reduced += a.reduced;
    if (d.reason.empty()) d.reason = a.reason;
    if (d.note.empty()) d.note = a.note;
  }
  return d;
}

// The mean of the seeds' per-frame spreads: how far one frame's f scatters.
double meanFrameSpread(const std::vector<PerFrameAverage>& per_seed) {
  double spread = 0.0;
  int seeds = 0;
  for (const auto& a : per_seed) {
    if (a.determined < 2) continue;
    spread += a.frame_spread_mm;
    ++seeds;
  }
  return seeds > 0 ? spread / seeds : 0.0;
}

std::string errorText(const OverSeeds& error) {
  if (error.seeds == 0) return "-";
  return error.seeds > 1 ? format("%+.4f ± %.4f", error.mean, error.spread) : format("%+.4f", error.mean);
}

std::string casesTable(const PaperVariantResult& v, const PaperTable2Reproduction& r) {
  std::string md = "| case | fit | stars per frame, mean (min-max) | frames determined | est. df (mm) | error (mm) ± "
                   "spread over seeds | one frame's spread (mm) | paper df / accuracy (mm) |\n|---|---|---|---|---|---|---|---|\n";
  for (const auto& c : v.cases) {
    const Determined d = determinedOf(c.per_seed);
    const std::string paper = format("%.4f / %.4f", c.paper_df_mm, c.paper_accuracy_mm);
    if (c.error_mm.seeds == 0) {
      md += "| " + caseLabel(c.selection) + " | " + toString(c.fit) + " | " + starsText(c.per_seed) +
            format(" | 0 of %d | not determined | - | - | ", d.frames) + paper + " |\n";
      md += "| | | | | *" + d.reason + "* | | | |\n";
      continue;
    }
    md += "| " + caseLabel(c.selection) + " | " + toString(c.fit) + " | " + starsText(c.per_seed) +
          format(" | %d of %d | %.4f | ", d.determined, d.frames, c.error_mm.mean + r.true_df_mm) + errorText(c.error_mm) +
          format(" | %.4f | ", meanFrameSpread(c.per_seed)) + paper + " |\n";
    if (d.determined < d.frames) md += "| | | | | *not determined in the others: " + d.reason + "* | | | |\n";
  }
  return md;
}

std::string ratiosTable(const PaperTable2Reproduction& r) {
  std::string md = "| variant | fit | ratio | starcal: mean ± spread over seeds | the paper's claim | the paper's Table 2 |\n"
                   "|---|---|---|---|---|---|\n";
  for (const auto& v : r.variants) {
    for (const auto& q : v.ratios) {
      const std::string name = q.numerator == StarSelection::kCase2 ? "case 2 / case 1" : "case 3 / case 1";
      std::string value = "not determined";
      if (q.ratio.seeds == 1) value = format("%.2f (1 seed)", q.ratio.mean);
      if (q.ratio.seeds > 1) value = format("%.2f ± %.2f (%d seeds)", q.ratio.mean, q.ratio.spread, q.ratio.seeds);
      md += "| " + v.name + " | " + toString(q.fit) + " | " + name + " | " + value +
            format(" | about %.0f | %.2f |\n", q.paper_claim, q.paper_table);
    }
  }
  return md;
}

const PaperVariantResult* curveVariant(const PaperTable2Reproduction& r) {
  for (const auto& v : r.variants) {
    if (!v.bands.empty()) return &v;
  }
  return nullptr;
}

std::string bandsTable(const PaperVariantResult& v) {
  std::string md = "| band (deg) | stars per frame, mean (min-max) |";
  for (PerFrameFit fit : kPerFrameFits) md.append(" ").append(toString(fit)).append(": error (mm) ± spread |");
  md += " joint: frames fitted with fewer parameters |\n|---|---|---|---|---|---|\n";
  for (std::size_t k = 0; k < v.bands.size(); k += std::size(kPerFrameFits)) {
    md += format("| %.0f-%.0f | ", v.bands[k].from_deg, v.bands[k].to_deg) + starsText(v.bands[k].per_seed) + " |";
    Determined joint;
    for (std::size_t f = 0; f < std::size(kPerFrameFits); ++f) {
      const BandResult& band = v.bands[k + f];
      const Determined d = determinedOf(band.per_seed);
      md.append(" ").append(errorText(band.error_mm));
      if (d.determined < d.frames) md += format(" (%d of %d frames)", d.determined, d.frames);
      md += " |";
      if (band.fit == PerFrameFit::kJoint) joint = d;
    }
    md += format(" %d of %d", joint.reduced, joint.determined) + (joint.note.empty() ? "" : ": " + joint.note) + " |\n";
  }
  return md;
}

std::string pointsTable(const PaperVariantResult& v) {
  std::string md = "| paper case | paper accuracy (mm) | fit | nearest band (deg) | its error (mm) | the curve reaches it at |\n"
                   "|---|---|---|---|---|---|\n";
  for (const auto& p : v.paper_points) {
    md += "| " + caseLabel(p.selection) + format(" | %.4f | ", p.paper_accuracy_mm) + toString(p.fit) +
          format(" | %.0f-%.0f | %+.4f | ", p.nearest_from_deg, p.nearest_to_deg, p.nearest_error_mm) +
          (p.reached_at_deg < 0 ? std::string("never") : format("%.2f deg", p.reached_at_deg)) + " |\n";
  }
  return md;
}

// Markdown's headings, paragraphs and pipe tables (all that paper.md uses) as HTML.
std::string htmlOfMarkdown(const std::string& md, const std::string& after_curve_heading) {
  std::istringstream lines(md);
  std::string line, html;
  bool in_table = false;
  for (int row = 0; std::getline(lines, line);) {
    if (in_table && (line.empty() || line[0] != '|')) html += "</table>\n", in_table = false;
    if (line.rfind("## ", 0) == 0) {
      html += "<h2>" + escapeHtml(line.substr(3)) + "</h2>\n";
      if (line.find("curve") != std::string::npos) html += after_curve_heading;
    } else if (line.rfind("# ", 0) == 0) {
      html += "<h1>" + escapeHtml(line.substr(2)) + "</h1>\n";
    } else if (!line.empty() && line[0] == '|') {
      if (!in_table) html += "<table>\n", in_table = true, row = 0;
      if (row++ == 1) continue;  // the |---| line
      const std::string cell = row == 1 ? "th" : "td";
      html += "<tr>";
      std::size_t at = 1;
      for (std::size_t next; (next = line.find(" |", at)) != std::string::npos; at = next + 2) {
        std::string text = escapeHtml(line.substr(at, next - at));
        // A cell of *emphasis* (a reason under its row).
        if (text.size() > 2 && text.front() == '*' && text.back() == '*') text = "<em>" + text.substr(1, text.size() - 2) + "</em>";
        html += "<" + cell + ">" + text + "</" + cell + ">";
      }
      html += "</tr>\n";
    } else if (!line.empty()) {
      html += "<p>" + escapeHtml(line) + "</p>\n";
    }
  }
  return html + (in_table ? "</table>\n" : "");
}

}  // namespace

std::string he2016PaperMarkdown(const PaperTable2Reproduction& r, const Sensor& sensor) {
  std::string md = "# He et al. 2016, Table 2, as the paper computed it\n\n";
  md += format("%d frames at the paper's pointing (RA %.0f deg, Dec %.0f deg, roll %.0f deg), seeds %llu-%llu, through "
               "render -> detect -> identify. Each frame is calibrated alone by plain least squares (eqs. 1-6) on the "
               "stars the case selects, and the per-frame focal lengths are averaged; a frame whose fit is not determined "
               "is counted and left out of the mean. ",
               r.options.frames, kPaperPointing.ra_deg, kPaperPointing.dec_deg, kPaperPointing.roll_deg,
               static_cast<unsigned long long>(r.options.first_seed),
               static_cast<unsigned long long>(r.options.first_seed + r.options.seeds - 1));
  md += format("True df = %.4f mm (nominal f %.2f mm), true principal point (%.3f, %.3f) mm, true q1 = %.2e mm^-2; "
               "beta_max = %.3f deg (eq. 15, epsilon 0.05 mm), gamma = %.1f deg.\n\n",
               r.true_df_mm, sensor.nominal.focal_mm, sensor.truth.cx_mm, sensor.truth.cy_mm, sensor.truth.q1,
               r.beta_max_deg, r.gamma_deg);
  md += "Error = the mean of a seed's per-frame focal lengths minus the true one, averaged over the seeds; spread = its "
        "sample standard deviation over the seeds; one frame's spread = the standard deviation of a single frame's f "
        "(mean over seeds). Fits: paper (f) frees f alone, cx and cy held at the nominal centre; paper (f, cx, cy) frees "
        "the three unknowns of eqs. 4-6; joint frees q1 as well, where the frame determines it (its notes call the stars it was given \"all stars\": "
        "they are the case's or the band's).\n\n";
  for (const auto& v : r.variants) {
    md += "## " + v.name + "\n\n";
    md += format("Catalog: %s, stars identified to V %.1f, calibration stars to V %.1f. Frames solved: %d of %d. "
                 "Catalog stars on the detector per case (1, 2, 3), to V %.1f: %d, %d, %d.\n\n",
                 v.catalog.c_str(), v.identified_to_magnitude, v.magnitude_limit, v.frames_solved, v.frames_offered,
                 v.magnitude_limit, v.catalog_stars_per_case[0],
                 v.catalog_stars_per_case[1], v.catalog_stars_per_case[2]);
    md += casesTable(v, r) + "\n";
  }
  md += "## Ratios against the paper's \"5 times and 10 times\"\n\n";
  md += "Per seed, |case-2 error| / |case-1 error| and |case-3 error| / |case-1 error|; the paper's own Table 2 gives "
        "0.0561 / 0.0116 and 0.1224 / 0.0116.\n\n" + ratiosTable(r) + "\n";
  if (const PaperVariantResult* v = curveVariant(r)) {
    md += format("## The curve behind the table: focal error against the stars' incidence-angle band (%s)\n\n", v->name.c_str());
    md += format("Every frame calibrated alone on the stars with band start <= alpha < band end (%.0f-deg bands from the "
                 "centre to the detector's corner), the per-frame f averaged as above.\n\n",
                 r.options.band_width_deg);
    md += bandsTable(*v) + "\n### The paper's three numbers on the curve\n\n" + pointsTable(*v);
  }
  return md;
}

namespace {

// One fit's band curve as (band centre, error) points, with the seeds' spread beside each.
struct CurvePoints {
  std::vector<std::pair<double, double>> xy;
  std::vector<double> spread;
};
CurvePoints curveOf(const PaperVariantResult& v, PerFrameFit fit, bool absolute) {
  CurvePoints curve;
  for (const auto& band : v.bands) {
    if (band.fit != fit || band.error_mm.seeds == 0) continue;
    curve.xy.push_back({0.5 * (band.from_deg + band.to_deg), absolute ? std::abs(band.error_mm.mean) : band.error_mm.mean});
    curve.spread.push_back(band.error_mm.spread);
  }
  return curve;
}

}  // namespace

// The paper's model on a log axis: its errors grow a hundredfold from the centre to the corner.
std::string he2016BandCurveSvg(const PaperTable2Reproduction& r) {
  const PaperVariantResult* v = curveVariant(r);
  if (!v) return "";
  SvgPlot plot("The paper's model, per frame: focal error by the stars' incidence angle",
               "incidence angle of the selected stars: band centre (deg)", "|mean f error| (mm), log scale", 640, 380);
  plot.setLogY(true);
  const double corner = v->bands.back().to_deg;
  double low = 1e300, high = 0.0;
  auto include = [&](double value) {
    if (value > 0.0) low = std::min(low, value), high = std::max(high, value);
  };
  const std::pair<PerFrameFit, const char*> fits[] = {{PerFrameFit::kPaperFocal, "#1f77b4"},
                                                       {PerFrameFit::kPaperFocalAndPrincipalPoint, "#d62728"}};
  for (const auto& [fit, colour] : fits) {
    const CurvePoints curve = curveOf(*v, fit, true);
    for (const auto& [x, y] : curve.xy) include(y);
    plot.line(curve.xy, colour, false, toString(fit));
    plot.points(curve.xy, colour, 3.0);
  }
  bool first = true;
  for (const auto& row : kPaperTable2) {
    include(row.accuracy_mm);
    plot.line({{0.0, row.accuracy_mm}, {corner, row.accuracy_mm}}, "#999999", true,
              first ? "the paper's Table 2: 0.0116, 0.0561, 0.1224 mm" : "");
    first = false;
  }
  std::vector<std::pair<double, double>> reached;
  for (const auto& p : v->paper_points) {
    if (p.fit == PerFrameFit::kPaperFocalAndPrincipalPoint && p.reached_at_deg >= 0) reached.push_back({p.reached_at_deg, p.paper_accuracy_mm});
  }
  plot.points(reached, "#000000", 5.0, "where the paper (f, cx, cy) curve reaches them");
  if (high > 0.0) plot.setRange(0.0, corner, low / 2, high * 2);
  return plot.render();
}

// The joint model on a linear axis, signed: its errors scatter about zero, where a log axis
// would show only how near zero each happened to fall.
std::string he2016JointBandCurveSvg(const PaperTable2Reproduction& r) {
  const PaperVariantResult* v = curveVariant(r);
  if (!v) return "";
  SvgPlot plot("The joint model, per frame: focal error by the stars' incidence angle",
               "incidence angle of the selected stars: band centre (deg)", "mean f error (mm)", 640, 300);
  const double corner = v->bands.back().to_deg;
  const CurvePoints curve = curveOf(*v, PerFrameFit::kJoint, false);
  plot.line({{0.0, 0.0}, {corner, 0.0}}, "#999999", true, "no error");
  plot.line(curve.xy, "#2ca02c", false, "joint");
  plot.errorBars(curve.xy, curve.spread, "#2ca02c", "spread over seeds");
  return plot.render();
}

std::string he2016ExperimentHtml(const std::string& paper_markdown, const std::string& band_curve_figures) {
  return "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>starcal experiment he2016</title>\n<style>\n"
         "body{font-family:sans-serif;margin:24px;max-width:1200px;color:#222}h1{font-size:22px}h2{font-size:18px;"
         "border-bottom:1px solid #ccc;padding-top:10px}table{border-collapse:collapse;margin:8px 0;font-size:13px}"
         "td,th{border:1px solid #bbb;padding:3px 7px;text-align:right}th{background:#eee}svg.plot{background:#fff;"
         "border:1px solid #ddd}\n</style></head><body>\n" +
         htmlOfMarkdown(paper_markdown, band_curve_figures) + "</body></html>\n";
}

}  // namespace starcal
