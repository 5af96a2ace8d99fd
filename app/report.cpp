#include "report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "svg.hpp"

namespace starcal::cli {
namespace {

std::string fixed(double v, int digits) {
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", digits, v);
  return text;
}

std::string scientific(double v) {
  char text[64];
  std::snprintf(text, sizeof text, "%.4e", v);
  return text;
}

// Every n-th element, so that plots stay small.
template <typename T>
std::vector<T> thinned(const std::vector<T>& values, std::size_t limit) {
  if (values.size() <= limit) return values;
  std::vector<T> out;
  const double step = double(values.size()) / limit;
  for (std::size_t i = 0; i < limit; ++i) out.push_back(values[static_cast<std::size_t>(i * step)]);
  return out;
}

void histogramOf(SvgPlot& plot, const std::vector<double>& values, double low, double high, int bins,
                 const std::string& colour, const std::string& label) {
  std::vector<double> edges(bins + 1), counts(bins, 0.0);
  for (int i = 0; i <= bins; ++i) edges[i] = low + (high - low) * i / bins;
  for (double v : values) {
    const int b = static_cast<int>((v - low) / (high - low) * bins);
    if (b >= 0 && b < bins) counts[b] += 1;
  }
  plot.histogram(edges, counts, colour, label);
}

std::string detectionSection(const ReportInput& in) {
  std::ostringstream s;
  s << "<h2>Detection and centroids</h2>\n";
  if (!in.detection) {
    s << "<p>No truth: centroid accuracy needs rendered frames.</p>\n";
    return s.str();
  }
  const auto& report = in.detection->report;
  std::vector<double> dx, dy;
  std::vector<std::pair<double, double>> scatter, crlb;
  for (const auto& r : in.detection->records) {
    if (r.saturated || r.blended || r.crowded) continue;
    if (r.snr >= 20) {
      dx.push_back(r.dx);
      dy.push_back(r.dy);
    }
    scatter.push_back({r.snr, std::sqrt(0.5 * (r.dx * r.dx + r.dy * r.dy))});
    crlb.push_back({r.snr, r.crlb_px});
  }
  SvgPlot histogram("Centroid error, SNR >= 20, isolated unsaturated stars", "error (px)", "stars");
  histogramOf(histogram, dx, -0.15, 0.15, 60, "#1f77b4", "x");
  histogramOf(histogram, dy, -0.15, 0.15, 60, "#d62728", "y");
  std::sort(crlb.begin(), crlb.end());
  SvgPlot versus("Centroid error vs SNR against the Cramer-Rao bound", "SNR", "error per axis (px)");
  versus.setLogX(true);
  versus.points(thinned(scatter, 4000), "#999", 1.2, "stars (rms of x, y)");
  std::vector<std::pair<double, double>> binned;
  for (const auto& bin : report["by_snr"]) {
    if (bin["centroid_stars"].get<int>() < 20) continue;
    const std::string label = bin["bin"];
    double low = 0, high = 0;
    if (std::sscanf(label.c_str(), "%lf-%lf", &low, &high) == 2) binned.push_back({std::sqrt(low * high), bin["rms_per_axis_px"]});
  }
  versus.points(binned, "#d62728", 4.0, "binned rms");
  versus.line(thinned(crlb, 400), "#2ca02c", true, "CRLB (Mortensen 2010)");
  s << "<div class=\"row\">" << histogram.render() << versus.render() << "</div>\n";
  s << "<table><tr><th>SNR</th><th>stars</th><th>found</th><th>completeness</th><th>rms/axis (px)</th><th>CRLB (px)</th>"
       "<th>rms/CRLB</th></tr>\n";
  for (const auto& bin : report["by_snr"]) {
    if (bin["stars"].get<int>() == 0) continue;
    s << "<tr><td>" << bin["bin"].get<std::string>() << "</td><td>" << bin["stars"] << "</td><td>" << bin["found"]
      << "</td><td>" << fixed(bin["completeness"], 4) << "</td><td>" << fixed(bin["rms_per_axis_px"], 4) << "</td><td>"
      << fixed(bin["crlb_per_axis_px"], 4) << "</td><td>" << fixed(bin["rms_over_crlb"], 3) << "</td></tr>\n";
  }
  const auto& c = report["centroid_snr_ge_20"];
  s << "</table>\n<p>SNR &ge; 20, isolated, unsaturated: " << c["stars"] << " stars, rms/axis "
    << fixed(c["rms_per_axis_px"], 4) << " px, bias (" << fixed(c["bias_x_px"], 5) << ", " << fixed(c["bias_y_px"], 5)
    << ") px. Completeness (SNR &ge; 10) " << fixed(100 * report["completeness_snr_ge_10"].get<double>(), 2)
    << " %, false detections " << fixed(report["false_detections_per_frame"], 3) << " per frame, S-curve max "
    << fixed(report["s_curve_max_abs_px"], 5) << " px.</p>\n";
  return s.str();
}

std::string identificationSection(const ReportInput& in) {
  std::ostringstream s;
  s << "<h2>Identification</h2>\n";
  std::vector<double> matches(in.matches_per_frame.begin(), in.matches_per_frame.end());
  if (!matches.empty()) {  // no plot without data: an empty plot has no scale to draw
    SvgPlot histogram("Matched stars per frame", "matches", "frames");
    const double top = *std::max_element(matches.begin(), matches.end()) + 1;
    histogramOf(histogram, matches, 0, top, std::min(50, static_cast<int>(top)), "#9467bd", "");
    SvgPlot times("Identification time per frame (the identifier alone)", "ms", "frames");
    const double slowest = in.identify_ms.empty() ? 1.0 : *std::max_element(in.identify_ms.begin(), in.identify_ms.end());
    histogramOf(times, in.identify_ms, 0, slowest * 1.05 + 1e-3, 40, "#8c564b", "");
    s << "<div class=\"row\">" << histogram.render() << times.render() << "</div>\n";
  }
  const auto& missed = in.summary.value("not_identified", nlohmann::json::array());
  if (!missed.empty()) {
    s << "<p>Frames not identified:</p>\n<table><tr><th>frame</th><th>reason</th></tr>\n";
    for (const auto& frame : missed) {
      s << "<tr><td>" << escapeHtml(frame["image"].get<std::string>()) << "</td><td style=\"text-align:left\">"
        << escapeHtml(frame["reason"].get<std::string>()) << "</td></tr>\n";
    }
    s << "</table>\n";
  }
  if (in.identification) {
    const auto& r = in.identification->report;
    s << "<table><tr><th>frames</th><th>solved, all matches correct</th><th>any wrong match</th><th>failed</th>"
         "<th>boresight error median</th><th>roll error median</th><th>time median / p99</th></tr><tr><td>"
      << r["frames"] << "</td><td>" << r["solved_correct_ge_5_matches"] << "</td><td>" << r["frames_with_any_wrong_match"]
      << "</td><td>" << r["failed"] << "</td><td>" << fixed(r["boresight_error_arcsec_median"], 1) << "&Prime;</td><td>"
      << fixed(r["roll_error_arcsec_median"], 1) << "&Prime;</td><td>" << fixed(r["time_ms_median"], 3) << " / "
      << fixed(r["time_ms_p99"], 3) << " ms</td></tr></table>\n";
  }
  return s.str();
}

std::string calibrationSection(const ReportInput& in) {
  std::ostringstream s;
  s << "<h2>Calibration</h2>\n";
  auto residual_points = [](const std::vector<PairAngleError>& errors) {
    std::vector<std::pair<double, double>> points;
    for (const auto& e : thinned(errors, 3000)) points.push_back({0.5 * (e.radius_a_px + e.radius_b_px), e.error_arcsec});
    return points;
  };
  if (in.calibrations.empty()) return s.str() + "<p>Nothing to calibrate: no frame was identified.</p>\n";
  SvgPlot before("Inter-star angle error, nominal camera", "mean radius of the pair (px)", "error (arcsec)");
  before.points(residual_points(in.residuals_before), "#ff7f0e", 1.2);
  s << "<div class=\"row\">" << before.render();
  if (!in.residuals_after.empty()) {
    SvgPlot after("Inter-star angle error, joint calibration", "mean radius of the pair (px)", "error (arcsec)");
    after.points(residual_points(in.residuals_after), "#1f77b4", 1.2);
    s << after.render();
  }
  s << "</div>\n";

  s << "<table><tr><th>model</th><th>stars</th><th>frames</th><th>pairs</th><th>f (mm)</th><th>cx (mm)</th><th>cy (mm)</th>"
       "<th>q1 (mm<sup>-2</sup>)</th><th>rms before / after (&Prime;)</th>"
    << (in.has_truth ? "<th>f error (&micro;m)</th><th>cx, cy error (&micro;m)</th>" : "") << "</tr>\n";
  std::vector<std::pair<double, double>> f_errors;
  std::vector<double> f_bars;
  int index = 0;
  for (const auto& c : in.calibrations) {
    const std::string name = c["model"].get<std::string>() + " / " + c["selection"].get<std::string>();
    if (!c.value("determined", true)) {
      s << "<tr><td>" << escapeHtml(name) << "</td><td colspan=\"10\">not determined: " << escapeHtml(c["reason"].get<std::string>())
        << "</td></tr>\n";
      ++index;
      continue;
    }
    const auto& p = c["parameters"];
    auto value = [&](const char* key) {
      return p.contains(key) ? fixed(p[key]["value"], 5) + " &plusmn; " + scientific(p[key]["standard_error"]) : std::string("fixed");
    };
    s << "<tr><td>" << escapeHtml(name) << "</td><td>" << c["stars"] << "</td><td>" << c["frames"] << "</td><td>" << c["pairs"]
      << "</td><td>" << value("f_mm") << "</td><td>" << value("cx_mm") << "</td><td>" << value("cy_mm") << "</td><td>"
      << (p.contains("q1") ? scientific(p["q1"]["value"]) + " &plusmn; " + scientific(p["q1"]["standard_error"]) : "0 (fixed)")
      << "</td><td>" << fixed(c["residual_rms_before_arcsec"], 2) << " / " << fixed(c["residual_rms_after_arcsec"], 2) << "</td>";
    if (in.has_truth && c.contains("error_vs_truth")) {
      const auto& e = c["error_vs_truth"];
      s << "<td>" << fixed(e["f_mm"].get<double>() * 1e3, 3) << "</td><td>" << fixed(e["cx_mm"].get<double>() * 1e3, 2) << ", "
        << fixed(e["cy_mm"].get<double>() * 1e3, 2) << "</td>";
      f_errors.push_back({double(index), e["f_mm"].get<double>() * 1e3});
      f_bars.push_back(p["f_mm"]["standard_error"].get<double>() * 1e3);
    }
    s << "</tr>\n";
    ++index;
  }
  s << "</table>\n<p>Standard errors: the dyadic sandwich estimate (pairs that share a star are correlated). The "
       "joint model is the recommended calibration: it fits what the data determine.</p>\n";
  if (in.has_truth && !f_errors.empty()) {
    SvgPlot estimates("Focal length error vs truth, +- standard error", "fit (order of the table)", "f error (um)");
    estimates.errorBars(f_errors, f_bars, "#d62728");
    estimates.line({{-0.5, 0.0}, {index - 0.5, 0.0}}, "#444", true);
    s << estimates.render();
  }
  return s.str();
}

std::string table2Section(const ReportInput& in) {
  // The paper's numbers belong to the paper's sensor only.
  if (!in.has_truth || in.sensor->name != "he2016" || in.calibrations.empty()) return "";
  struct Paper {
    const char* selection;
    double df, accuracy;
  };
  const Paper paper[] = {{"case1", 0.8816, 0.0116}, {"case2", 0.9261, 0.0561}, {"case3", 0.9924, 0.1224}};
  std::ostringstream s;
  const double true_df = in.sensor->truth.focal_mm - in.sensor->nominal.focal_mm;
  s << "<h2>He et al. 2016, Table 2, from this run</h2>\n<p>One run of this pipeline (the frames above); "
       "<code>starcal experiment he2016</code> repeats it over seeds and adds the paper's fixed pointing. True df = "
    << fixed(true_df, 4) << " mm.</p>\n<table><tr><th>selection</th><th>model</th><th>pairs</th><th>est. df (mm)</th>"
       "<th>error (mm)</th><th>std. error (mm)</th><th>paper df (mm)</th><th>paper accuracy (mm)</th></tr>\n";
  for (const auto& c : in.calibrations) {
    const std::string selection = c["selection"], model = c["model"];
    std::string paper_df = "-", paper_accuracy = "-";
    for (const auto& p : paper) {
      if (model == "paper" && selection == p.selection) {
        paper_df = fixed(p.df, 4);
        paper_accuracy = fixed(p.accuracy, 4);
      }
    }
    if (!c.value("determined", true)) {
      s << "<tr><td>" << selection << "</td><td>" << model << "</td><td colspan=\"4\">not determined</td><td>" << paper_df
        << "</td><td>" << paper_accuracy << "</td></tr>\n";
      continue;
    }
    const double f = c["camera"]["focal_mm"];
    s << "<tr><td>" << selection << "</td><td>" << model << "</td><td>" << c["pairs"] << "</td><td>"
      << fixed(f - in.sensor->nominal.focal_mm, 4) << "</td><td>" << fixed(f - in.sensor->truth.focal_mm, 5) << "</td><td>"
      << fixed(c["parameters"]["f_mm"]["standard_error"], 5) << "</td><td>" << paper_df << "</td><td>" << paper_accuracy
      << "</td></tr>\n";
  }
  s << "</table>\n";
  return s.str();
}

std::string distortionSection(const ReportInput& in) {
  if (!in.joint_camera && !in.has_truth) return "";
  SvgPlot field("Distortion field (x10): true vs estimated", "x (px)", "y (px)", 560, 560);
  field.flipY();
  field.equalAspect();
  auto arrows_of = [](const CameraModel& c) {
    std::vector<SvgPlot::Arrow> arrows;
    const Eigen::Vector2d principal(c.cx_mm, c.cy_mm);
    for (int gy = 0; gy <= 8; ++gy) {
      for (int gx = 0; gx <= 8; ++gx) {
        const Eigen::Vector2d ideal_px(gx * (c.width_px - 1) / 8.0, gy * (c.height_px - 1) / 8.0);
        const Eigen::Vector2d ideal_mm = mmFromPixel(c, ideal_px) - principal;
        const Eigen::Vector2d distorted = pixelFromMm(c, distortedFromIdeal(c, ideal_mm) + principal);
        arrows.push_back({ideal_px.x(), ideal_px.y(), 10.0 * (distorted.x() - ideal_px.x()), 10.0 * (distorted.y() - ideal_px.y())});
      }
    }
    return arrows;
  };
  const CameraModel& frame = in.has_truth ? in.sensor->truth : *in.joint_camera;
  const double w = frame.width_px - 0.5, h = frame.height_px - 0.5;
  field.line({{-0.5, -0.5}, {w, -0.5}, {w, h}, {-0.5, h}, {-0.5, -0.5}}, "#888", false, "detector");
  if (in.has_truth) field.arrows(arrows_of(in.sensor->truth), "#2ca02c", "true");
  if (in.joint_camera) field.arrows(arrows_of(*in.joint_camera), "#d62728", "estimated (joint)");
  return "<h2>Distortion field</h2>\n<p>Arrows from the ideal to the distorted position, magnified ten times; where the "
         "estimate is right the red arrows cover the green ones.</p>\n" + field.render();
}

}  // namespace

std::string reportHtml(const ReportInput& in) {
  std::ostringstream s;
  s << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>starcal report</title>\n<style>\n"
       "body{font-family:sans-serif;margin:24px;max-width:1200px;color:#222}h1{font-size:22px}h2{font-size:18px;"
       "border-bottom:1px solid #ccc;padding-top:10px}table{border-collapse:collapse;margin:8px 0;font-size:13px}"
       "td,th{border:1px solid #bbb;padding:3px 7px;text-align:right}th{background:#eee}.row{display:flex;flex-wrap:wrap;"
       "gap:12px}svg.plot{background:#fff;border:1px solid #ddd}\n</style></head><body>\n";
  const auto& summary = in.summary;
  s << "<h1>starcal report</h1>\n<p>Sensor <code>" << escapeHtml(summary.value("sensor", std::string())) << "</code>, "
    << summary.value("frames", 0) << " frames, " << summary.value("frames_identified", 0) << " identified, "
    << summary.value("frames_failed_to_process", 0) << " could not be processed. Wall time "
    << fixed(in.timings.value("wall_s", 0.0), 2) << " s, CPU time " << fixed(in.timings.value("process_cpu_s", 0.0), 2)
    << " s.</p>\n";
  if (in.timings.contains("stage_seconds")) {
    s << "<table><tr><th>stage</th><th>time (s, wall clock per frame, summed over frames; frames run " << in.timings.value("threads", 1)
      << " at a time)</th></tr>\n";
    for (const auto& [stage, seconds] : in.timings["stage_seconds"].items()) {
      s << "<tr><td>" << escapeHtml(stage) << "</td><td>" << fixed(seconds.get<double>(), 3) << "</td></tr>\n";
    }
    s << "</table>\n";
  }
  s << detectionSection(in) << identificationSection(in) << calibrationSection(in) << table2Section(in)
    << distortionSection(in);
  if (!in.thumbnail_png.empty()) {
    s << "<h2>Frame</h2>\n<p>" << escapeHtml(in.thumbnail_caption) << "</p>\n<img alt=\"frame view\" width=\"640\" src=\"data:image/png;base64,"
      << base64(in.thumbnail_png) << "\">\n";
  }
  s << "</body></html>\n";
  return s.str();
}

}  // namespace starcal::cli
