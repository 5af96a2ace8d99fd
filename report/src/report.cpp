#include "starcal/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "starcal/files.hpp"
#include "starcal/inspect.hpp"
#include "starcal/sky.hpp"
#include "svg.hpp"

namespace starcal {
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

// Each SNR bin of the table with centroids in it, at the median SNR of its stars: open-ended bins
// ("< 3", ">= 300") have no middle of their own, and every row of the table is a point.
std::vector<std::pair<double, double>> binnedRms(const DetectionEvaluation& detection,
                                                 const std::vector<std::pair<double, double>>& snr_and_error) {
  std::vector<std::pair<double, double>> binned;
  for (const auto& [bin, centroid] : detection.by_snr) {
    if (bin.stars == 0 || centroid.stars == 0) continue;
    std::vector<double> snrs;
    for (const auto& [snr, error] : snr_and_error) {
      if (snr >= bin.low && snr < bin.high) snrs.push_back(snr);
    }
    if (snrs.empty()) continue;
    std::nth_element(snrs.begin(), snrs.begin() + snrs.size() / 2, snrs.end());
    binned.push_back({snrs[snrs.size() / 2], centroid.rms_per_axis_px});
  }
  return binned;
}

std::string detectionSection(const RunResult& run) {
  std::ostringstream s;
  s << "<h2>Detection and centroids</h2>\n";
  if (!run.summary.detection) {
    s << "<p>No truth: centroid accuracy needs rendered frames.</p>\n";
    return s.str();
  }
  const DetectionEvaluation& detection = *run.summary.detection;
  std::vector<double> dx, dy;
  std::vector<std::pair<double, double>> scatter, crlb;
  for (const auto& r : detection.records) {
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
  versus.points(binnedRms(detection, scatter), "#d62728", 4.0, "rms of each SNR bin of the table");
  versus.line(thinned(crlb, 400), "#2ca02c", true, "CRLB (Mortensen 2010)");
  s << "<div class=\"row\">" << histogram.render() << versus.render() << "</div>\n";
  s << "<table><tr><th>SNR</th><th>stars</th><th>found</th><th>completeness</th><th>rms/axis (px)</th><th>CRLB (px)</th>"
       "<th>rms/CRLB</th></tr>\n";
  for (const auto& [bin, centroid] : detection.by_snr) {
    if (bin.stars == 0) continue;
    s << "<tr><td>" << bin.bin << "</td><td>" << bin.stars << "</td><td>" << bin.found << "</td><td>"
      << fixed(bin.completeness(), 4) << "</td><td>" << fixed(centroid.rms_per_axis_px, 4) << "</td><td>"
      << fixed(centroid.crlb_per_axis_px, 4) << "</td><td>" << fixed(centroid.rmsOverCrlb(), 3) << "</td></tr>\n";
  }
  const auto& c = detection.centroid_snr_ge_20;
  s << "</table>\n<p>SNR &ge; 20, isolated, unsaturated: " << c.stars << " stars, rms/axis " << fixed(c.rms_per_axis_px, 4)
    << " px, bias (" << fixed(c.bias_x_px, 5) << ", " << fixed(c.bias_y_px, 5) << ") px. Completeness (SNR &ge; 10) "
    << fixed(100 * detection.completenessSnrGe10(), 2) << " %, false detections " << fixed(detection.falseDetectionsPerFrame(), 3)
    << " per frame, S-curve max " << fixed(detection.s_curve_max_abs_px, 5) << " px.</p>\n";
  return s.str();
}

std::string identificationPlots(const RunResult& run) {
  std::vector<double> matches, identify_ms;
  for (const auto& frame : run.frames) {
    if (!frame.processed) continue;
    matches.push_back(static_cast<double>(frame.id.matches.size()));
    if (!frame.from_earlier_run) identify_ms.push_back(frame.id.time_ms);  // the identifier, not its file writing
  }
  if (matches.empty()) return "";  // no plot without data: an empty plot has no scale to draw
  SvgPlot histogram("Matched stars per frame", "matches", "frames");
  const double top = *std::max_element(matches.begin(), matches.end()) + 1;
  histogramOf(histogram, matches, 0, top, std::min(50, static_cast<int>(top)), "#9467bd", "");
  SvgPlot times("Identification time per frame (the identifier alone)", "ms", "frames");
  const double slowest = identify_ms.empty() ? 1.0 : *std::max_element(identify_ms.begin(), identify_ms.end());
  histogramOf(times, identify_ms, 0, slowest * 1.05 + 1e-3, 40, "#8c564b", "");
  return "<div class=\"row\">" + histogram.render() + times.render() + "</div>\n";
}

std::string notIdentifiedTable(const RunResult& run) {
  if (run.summary.not_identified.empty()) return "";
  std::ostringstream s;
  s << "<p>Frames not identified:</p>\n<table><tr><th>frame</th><th>reason</th></tr>\n";
  for (const auto& frame : run.summary.not_identified) {
    s << "<tr><td>" << escapeHtml(frame.image) << "</td><td style=\"text-align:left\">" << escapeHtml(frame.text) << "</td></tr>\n";
  }
  return s.str() + "</table>\n";
}

std::string identificationSection(const RunResult& run) {
  std::ostringstream s;
  s << "<h2>Identification</h2>\n" << identificationPlots(run) << notIdentifiedTable(run);
  if (run.summary.identification) {
    const IdentifyEvaluation& r = *run.summary.identification;
    s << "<table><tr><th>frames</th><th>solved, all matches correct</th><th>any wrong match</th><th>failed</th>"
         "<th>boresight error median</th><th>roll error median</th><th>time median / p99</th></tr><tr><td>"
      << r.frames << "</td><td>" << r.solved << "</td><td>" << r.frames_with_wrong << "</td><td>" << r.failed << "</td><td>"
      << fixed(r.boresight_error_arcsec_median, 1) << "&Prime;</td><td>" << fixed(r.roll_error_arcsec_median, 1)
      << "&Prime;</td><td>";
    // A merge that combined its shards did not read the frames' identification times.
    if (run.summary.calibrations_combined_from_shards > 0) {
      s << "in the shards' reports";
    } else {
      s << fixed(r.time_ms_median, 3) << " / " << fixed(r.time_ms_p99, 3) << " ms";
    }
    s << "</td></tr></table>\n";
  }
  return s.str();
}

// "05h35m21.7s" (units_per_degree 1/15) or "-05°18′04.0″".
std::string sexagesimal(double value, double units_per_degree, const char* const marks[3], bool with_sign) {
  double rest = std::abs(value) * units_per_degree;
  const int whole = static_cast<int>(rest);
  rest = (rest - whole) * 60.0;
  const int minutes = static_cast<int>(rest);
  const double seconds = (rest - minutes) * 60.0;
  char text[64];
  std::snprintf(text, sizeof text, "%s%02d%s%02d%s%04.1f%s", with_sign ? (value < 0.0 ? "&minus;" : "+") : "", whole, marks[0],
                minutes, marks[1], seconds, marks[2]);
  return text;
}

std::string frameRow(const FrameRecord& frame, const std::string& out_dir) {
  static const char* const kHours[3] = {"h", "m", "s"};
  static const char* const kDegrees[3] = {"&deg;", "&prime;", "&Prime;"};
  const Identification& id = frame.id;
  std::ostringstream s;
  s << "<tr><td style=\"text-align:left\">" << escapeHtml(fileName(frame.image)) << "</td>";
  if (!frame.processed) return s.str() + "<td colspan=\"9\" style=\"text-align:left\">not processed</td></tr>\n";
  if (!id.solved) {
    return s.str() + "<td style=\"text-align:left\" colspan=\"9\">not identified: " + escapeHtml(id.reason) + "</td></tr>\n";
  }
  const std::string wcs = frameNameOf(frame.image) + ".wcs";
  std::error_code error;
  const bool has_wcs = std::filesystem::exists(joinPath(out_dir, wcs), error);
  char probability[32];
  std::snprintf(probability, sizeof probability, "%.1e", id.false_match_probability);
  s << "<td>solved</td><td>" << fixed(id.centre_ra_deg, 4) << "&deg;<br>" << sexagesimal(id.centre_ra_deg, 1.0 / 15.0, kHours, false)
    << "</td><td>" << fixed(id.centre_dec_deg, 4) << "&deg;<br>" << sexagesimal(id.centre_dec_deg, 1.0, kDegrees, true) << "</td><td>"
    << fixed(id.attitude.roll_deg, 2) << "&deg;</td><td>" << fixed(id.pixel_scale_arcsec, 3) << "&Prime;</td><td>" << id.matches.size()
    << " / " << id.predicted_stars << "</td><td>" << probability << "</td><td>" << fixed(id.residual_rms_px, 2) << "</td><td>"
    << (has_wcs ? "<a href=\"" + escapeHtml(wcs) + "\">" + escapeHtml(wcs) + "</a>" : std::string("-")) << "</td></tr>\n";
  return s.str();
}

// Photographs: where each frame looks, from its own identification.
std::string framesTable(const RunResult& run, const std::string& out_dir) {
  if (run.simulate) return "";
  std::ostringstream s;
  s << "<h2>Frames</h2>\n<p>Each solved frame's image centre (pixel ((w&minus;1)/2, (h&minus;1)/2)) on the sky, the roll, the "
       "pixel scale there, the catalog stars matched of those predicted on the frame, the probability that chance explains "
       "the matches, and the position residual of the frame's own fit; the <code>.wcs</code> is the frame's FITS WCS "
       "header.</p>\n<table class=\"pointings\"><tr><th>frame</th><th>status</th><th>centre RA</th><th>centre Dec</th><th>roll</th>"
       "<th>pixel scale</th><th>matched / predicted</th><th>P(chance)</th><th>residual (px)</th><th>WCS</th></tr>\n";
  for (const FrameRecord& frame : run.frames) s << frameRow(frame, out_dir);
  return s.str() + "</table>\n";
}

// A value with its standard error in plain decimals ("2851.62 &plusmn; 0.36 px"), or why it was held.
std::string valueWithError(double value, double error, int digits, const char* unit) {
  return fixed(value, digits) + " &plusmn; " + fixed(error, digits) + " " + unit;
}

// The recommended calibration as a star-sensor engineer reads it: verdict, warnings, what was held
// and why, every value in px and mm.
std::string recommendedCalibration(const RunResult& run) {
  const CalibrationResult* joint = run.joint();
  if (!joint) return "";
  const CalibrationQuality quality = assessCalibration(*joint);
  const CameraModel& c = joint->camera;
  const double pitch = c.pitch_mm;
  std::ostringstream s;
  s << "<h3>Recommended calibration (joint model)</h3>\n<p><b>Quality: " << (quality.weak ? "weak" : "good") << "</b>";
  if (!quality.warnings.empty()) {
    s << "</p>\n<ul>";
    for (const auto& warning : quality.warnings) s << "<li>WARNING: " << escapeHtml(warning) << "</li>";
    s << "</ul>\n<p>";
  } else {
    s << ". ";
  }
  s << "Largest correlation " << fixed(quality.largest_correlation, 3) << " (" << escapeHtml(quality.most_correlated) << ").";
  if (!joint->note.empty()) s << " Note: " << escapeHtml(joint->note) << ".";
  // Pixels first: a photographer knows the image, rarely the pitch; millimetres only when the
  // pitch was given (otherwise they would be those of an assumed 5 um).
  s << "</p>\n<table class=\"recommended\"><tr><th>parameter</th><th>px</th>" << (c.pitch_known ? "<th>mm</th>" : "") << "</tr>\n";
  const CameraInPixels px = cameraInPixels(c);
  const auto row = [&](const char* label, CameraParameter parameter, double value_px, double value_mm) {
    const double se_mm = standardErrorOf(*joint, parameter);
    const bool held = std::find(joint->parameters.begin(), joint->parameters.end(), parameter) == joint->parameters.end();
    s << "<tr><td style=\"text-align:left\">" << label << "</td><td>"
      << (held ? fixed(value_px, 2) + " px (held)" : valueWithError(value_px, se_mm / pitch, 2, "px")) << "</td>";
    if (c.pitch_known) s << "<td>" << (held ? fixed(value_mm, 5) + " mm (held)" : valueWithError(value_mm, se_mm, 5, "mm")) << "</td>";
    s << "</tr>\n";
  };
  row("focal length f", CameraParameter::kFocal, px.focal_px, c.focal_mm);
  const char* where = c.pitch_known ? " (image pixels; mm from the detector centre)" : " (image pixels, (0, 0) the top-left pixel's centre)";
  row(("principal point x" + std::string(where)).c_str(), CameraParameter::kCx, px.principal_x_px, c.cx_mm);
  row(("principal point y" + std::string(where)).c_str(), CameraParameter::kCy, px.principal_y_px, c.cy_mm);
  s << "</table>\n<p>Radial distortion: OpenCV's k1 = " << fixed(px.k1, 5) << " (normalised coordinates, whatever the pitch)";
  if (c.pitch_known && c.distortion_model == DistortionModel::kRadial) s << ", q1 = " << scientific(c.q1) << " mm<sup>&minus;2</sup>";
  for (const auto& [name, error_px] : quality.standard_errors_px) {
    if (name == "q1_at_corner") s << "; standard error " << fixed(error_px, 3) << " px at the detector corner";
  }
  s << ".";
  if (c.distortion_model == DistortionModel::kBrownConrady) {
    s << " Decentering (Brown&ndash;Conrady): p1 = " << valueWithError(px.p1, standardErrorOf(*joint, CameraParameter::kP1), 6, "")
      << ", p2 = " << valueWithError(px.p2, standardErrorOf(*joint, CameraParameter::kP2), 6, "") << ".";
  }
  if (c.parity < 0) s << " The frames are mirror images (parity &minus;1: fx &lt; 0 in OpenCV's camera matrix).";
  if (joint->model_choice) s << " " << escapeHtml(describeModelChoice(*joint)) << ".";
  // As the console: a rendered sky without a time and place has no atmosphere to speak of.
  if (!run.simulate || joint->sky != kUncorrectedSkyNote) s << " Sky: " << escapeHtml(joint->sky) << ".";
  s << "</p>\n";
  return s.str();
}

std::vector<std::pair<double, double>> residualPoints(const std::vector<PairAngleError>& errors) {
  std::vector<std::pair<double, double>> points;
  for (const auto& e : thinned(errors, 3000)) points.push_back({0.5 * (e.radius_a_px + e.radius_b_px), e.error_arcsec});
  return points;
}

// Up to 20 frames, evenly spread: the plots show a few thousand points, and a campaign's pairs
// (millions) would cost more memory than the whole run.
std::vector<CalibrationFrame> plottedFrames(const std::vector<CalibrationFrame>& frames) {
  std::vector<CalibrationFrame> some;
  const std::size_t stride = std::max<std::size_t>(1, (frames.size() + 19) / 20);
  for (std::size_t k = 0; k < frames.size(); k += stride) some.push_back(frames[k]);
  return some;
}

std::string residualPlots(const RunResult& run) {
  const std::vector<CalibrationFrame> frames = plottedFrames(run.calibration_frames);
  SvgPlot before("Inter-star angle error, nominal camera", "mean radius of the pair (px)", "error (arcsec)");
  before.points(residualPoints(pairAngleErrors(frames, run.sensor.nominal)), "#ff7f0e", 1.2);
  std::string html = "<div class=\"row\">" + before.render();
  if (const CalibrationResult* joint = run.joint()) {
    SvgPlot after("Inter-star angle error, joint calibration", "mean radius of the pair (px)", "error (arcsec)");
    after.points(residualPoints(pairAngleErrors(frames, joint->camera)), "#1f77b4", 1.2);
    html += after.render();
  }
  return html + "</div>\n";
}

// "value +- standard error" of a free parameter, or `held` when it was not fitted.
std::string parameterText(const CalibrationResult& r, CameraParameter parameter, bool scientific_value, const char* held) {
  for (std::size_t a = 0; a < r.parameters.size(); ++a) {
    if (r.parameters[a] != parameter) continue;
    const auto index = static_cast<Eigen::Index>(a);
    return (scientific_value ? scientific(r.values[index]) : fixed(r.values[index], 5)) + " &plusmn; " +
           scientific(r.standard_errors[index]);
  }
  return held;
}

std::string calibrationRow(const CalibrationOutcome& outcome, bool with_truth, const CameraModel& truth) {
  const std::string name = toString(outcome.fit.model) + " / " + toString(outcome.fit.selection);
  if (!outcome.result) {
    return "<tr><td>" + escapeHtml(name) + "</td><td colspan=\"10\">not determined: " + escapeHtml(outcome.reason) + "</td></tr>\n";
  }
  const CalibrationResult& r = *outcome.result;
  std::ostringstream s;
  s << "<tr><td>" << escapeHtml(name) << "</td><td>" << r.stars << "</td><td>" << r.frames << "</td><td>" << r.pairs << "</td><td>"
    << parameterText(r, CameraParameter::kFocal, false, "fixed") << "</td><td>" << parameterText(r, CameraParameter::kCx, false, "fixed") << "</td><td>"
    << parameterText(r, CameraParameter::kCy, false, "fixed") << "</td><td>" << parameterText(r, CameraParameter::kQ1, true, "0 (fixed)") << "</td><td>"
    << fixed(r.rms_before_arcsec, 2) << " / " << fixed(r.rms_after_arcsec, 2) << "</td>";
  if (with_truth) {
    s << "<td>" << fixed((r.camera.focal_mm - truth.focal_mm) * 1e3, 3) << "</td><td>" << fixed((r.camera.cx_mm - truth.cx_mm) * 1e3, 2)
      << ", " << fixed((r.camera.cy_mm - truth.cy_mm) * 1e3, 2) << "</td>";
  }
  s << "</tr>\n";
  return s.str();
}

// |f error| on a log axis: the fits differ by orders of magnitude, and a linear axis showed only the worst.
std::string focalErrorPlot(const RunResult& run) {
  std::vector<std::pair<double, double>> errors;
  std::vector<double> bars;
  const auto& calibrations = run.summary.calibrations;
  for (std::size_t k = 0; k < calibrations.size(); ++k) {
    if (!calibrations[k].result) continue;
    const CalibrationResult& r = *calibrations[k].result;
    errors.push_back({double(k), std::abs(r.camera.focal_mm - run.sensor.truth.focal_mm) * 1e3});
    bars.push_back(standardErrorOf(r, CameraParameter::kFocal) * 1e3);
  }
  if (errors.empty()) return "";
  SvgPlot plot("|Focal length error| vs truth, and the standard error", "fit (model / selection, as in the table)",
               "\u00b5m");
  plot.setLogY(true);
  std::vector<std::string> names;
  for (const auto& outcome : calibrations) names.push_back(toString(outcome.fit.model) + " / " + toString(outcome.fit.selection));
  plot.setXCategories(names);
  double low = 1e300, high = 0.0;
  for (std::size_t i = 0; i < errors.size(); ++i) {
    for (double v : {errors[i].second, bars[i]}) {
      if (v > 0.0) low = std::min(low, v), high = std::max(high, v);
    }
  }
  if (high > 0.0) plot.setRange(-0.5, calibrations.size() - 0.5, low / 2, high * 2);
  plot.points(errors, "#d62728", 4.0, "|f error|");
  std::vector<std::pair<double, double>> standard_errors;
  for (std::size_t i = 0; i < errors.size(); ++i) standard_errors.push_back({errors[i].first, bars[i]});
  plot.points(standard_errors, "#1f77b4", 3.0, "standard error");
  return plot.render();
}

std::string calibrationSection(const RunResult& run) {
  std::ostringstream s;
  s << "<h2>Calibration</h2>\n";
  if (run.summary.calibrations.empty()) return s.str() + "<p>Nothing to calibrate: no frame was identified.</p>\n";
  s << residualPlots(run);
  s << "<table><tr><th>model</th><th>stars</th><th>frames</th><th>pairs</th><th>f (mm)</th><th>cx (mm)</th><th>cy (mm)</th>"
       "<th>q1 (mm<sup>-2</sup>)</th><th>rms before / after (&Prime;)</th>"
    << (run.simulate ? "<th>f error (&micro;m)</th><th>cx, cy error (&micro;m)</th>" : "") << "</tr>\n";
  for (const auto& outcome : run.summary.calibrations) s << calibrationRow(outcome, run.simulate, run.sensor.truth);
  s << "</table>\n<p>Standard errors: a sandwich estimate (pairs that share a star are correlated; pairs the robust weights bound count by their bounded influence). The "
       "joint model is the recommended calibration: it fits what the data determine.</p>\n";
  if (run.simulate) s << focalErrorPlot(run);
  return s.str() + (run.simulate ? recommendedCalibration(run) : "");  // photographs: shown first, unfolded
}

std::string table2Section(const RunResult& run) {
  // The paper's numbers belong to the paper's sensor only.
  if (!run.simulate || run.sensor.name != "he2016" || run.summary.calibrations.empty()) return "";
  std::ostringstream s;
  const Sensor& sensor = run.sensor;
  s << "<h2>He et al. 2016, Table 2, from this run</h2>\n<p>One run of this pipeline (the frames above); "
       "<code>starcal experiment he2016</code> repeats it over seeds and adds the paper's fixed pointing. True df = "
    << fixed(sensor.truth.focal_mm - sensor.nominal.focal_mm, 4)
    << " mm.</p>\n<table><tr><th>selection</th><th>model</th><th>pairs</th><th>est. df (mm)</th>"
       "<th>error (mm)</th><th>std. error (mm)</th><th>paper df (mm)</th><th>paper accuracy (mm)</th></tr>\n";
  for (const auto& outcome : run.summary.calibrations) {
    const std::string selection = toString(outcome.fit.selection), model = toString(outcome.fit.model);
    std::string paper_df = "-", paper_accuracy = "-";
    for (const auto& p : kPaperTable2) {
      if (outcome.fit.model == CalibrationModel::kPaper && outcome.fit.selection == p.selection) {
        paper_df = fixed(p.df_mm, 4);
        paper_accuracy = fixed(p.accuracy_mm, 4);
      }
    }
    s << "<tr><td>" << selection << "</td><td>" << model << "</td>";
    if (!outcome.result) {
      s << "<td colspan=\"4\">not determined</td><td>" << paper_df << "</td><td>" << paper_accuracy << "</td></tr>\n";
      continue;
    }
    const double f = outcome.result->camera.focal_mm;
    s << "<td>" << outcome.result->pairs << "</td><td>" << fixed(f - sensor.nominal.focal_mm, 4) << "</td><td>"
      << fixed(f - sensor.truth.focal_mm, 5) << "</td><td>" << fixed(standardErrorOf(*outcome.result, CameraParameter::kFocal), 5) << "</td><td>"
      << paper_df << "</td><td>" << paper_accuracy << "</td></tr>\n";
  }
  s << "</table>\n";
  return s.str();
}

std::string distortionSection(const RunResult& run) {
  const CalibrationResult* joint = run.joint();
  if (!joint && !run.simulate) return "";
  SvgPlot field(run.simulate ? "Distortion field (x10): true vs estimated" : "Distortion field (x10) of the joint calibration",
                "x (px)", "y (px)", 560, 560);
  field.flipY();
  field.equalAspect();
  auto arrows_of = [](const CameraModel& c) {
    std::vector<SvgPlot::Arrow> arrows;
    for (int gy = 0; gy <= 8; ++gy) {
      for (int gx = 0; gx <= 8; ++gx) {
        const Eigen::Vector2d ideal_px(gx * (c.width_px - 1) / 8.0, gy * (c.height_px - 1) / 8.0);
        const Eigen::Vector2d ideal_mm = principalMmFromPixel(c, ideal_px);
        const Eigen::Vector2d distorted = pixelFromPrincipalMm(c, distortedFromIdeal(c, ideal_mm));
        arrows.push_back({ideal_px.x(), ideal_px.y(), 10.0 * (distorted.x() - ideal_px.x()), 10.0 * (distorted.y() - ideal_px.y())});
      }
    }
    return arrows;
  };
  const CameraModel& frame = run.simulate ? run.sensor.truth : joint->camera;
  const double w = frame.width_px - 0.5, h = frame.height_px - 0.5;
  field.line({{-0.5, -0.5}, {w, -0.5}, {w, h}, {-0.5, h}, {-0.5, -0.5}}, "#888", false, "detector");
  if (run.simulate) field.arrows(arrows_of(run.sensor.truth), "#2ca02c", "true");
  if (joint) field.arrows(arrows_of(joint->camera), "#d62728", "estimated (joint)");
  const std::string caption = run.simulate ? "Arrows from the ideal to the distorted position, magnified ten times; where the "
                                             "estimate is right the red arrows cover the green (true) ones."
                                           : "Arrows from the ideal to the distorted position that the joint calibration "
                                             "estimates, magnified ten times (no truth is known for photographs).";
  return "<h2>Distortion field</h2>\n<p>" + caption + "</p>\n" + field.render();
}

bool imageOnDisk(const FrameRecord& r) {
  std::error_code error;
  return r.processed && std::filesystem::exists(r.image, error);
}

// One frame's view with its spots and identified stars, as an embedded PNG, and its caption.
std::pair<std::string, std::string> frameView(const RunResult& run, const FrameRecord& frame, double longest_px) {
  const Image image = loadImage(frame.image).image;
  FrameOverlay overlay;
  overlay.spots = &frame.spots;
  overlay.identification = &frame.id;
  overlay.truth = frame.truth ? &*frame.truth : nullptr;
  overlay.catalog = &run.catalog;
  const auto png = encodePng(inspectionView(image, overlay, longest_px / std::max(image.width, image.height)));
  return {"data:image/png;base64," + base64(png), fileName(frame.image) + ": " + overlayLegend(overlay)};
}

// Rendered runs: the view of one frame (an identified one when there is one).
std::string renderedFrameSection(const RunResult& run) {
  auto first = std::find_if(run.frames.begin(), run.frames.end(), [](const FrameRecord& r) { return imageOnDisk(r) && r.id.solved; });
  if (first == run.frames.end()) first = std::find_if(run.frames.begin(), run.frames.end(), imageOnDisk);
  if (first == run.frames.end()) return "<h2>Frame</h2>\n<p>No frame image was written (--save-frames none).</p>\n";
  const auto [source, caption] = frameView(run, *first, 640.0);
  return "<h2>Frame</h2>\n<p>" + escapeHtml(caption) + "</p>\n<img alt=\"frame view\" width=\"640\" src=\"" + source + "\">\n";
}

// Photographs: a thumbnail of each frame (the first kViewed) with its identified stars; a click
// shows it at full size (a checkbox and CSS: the report has no scripts, and each view is embedded
// once).
std::string photographFrameSection(const RunResult& run) {
  constexpr int kViewed = 24;
  std::ostringstream s;
  std::string legend;
  std::ostringstream views;
  int shown = 0;
  for (const FrameRecord& frame : run.frames) {
    if (!imageOnDisk(frame) || shown == kViewed) continue;
    const auto [source, caption] = frameView(run, frame, 640.0);
    if (legend.empty()) legend = caption.substr(caption.find(": ") + 2);
    const std::string own = fileName(frame.image) + ": " +
                            (frame.id.solved ? std::to_string(frame.id.matches.size()) + " of " + std::to_string(frame.id.predicted_stars) +
                                                   " predicted stars matched"
                                             : "not identified");
    views << "<div class=\"view\"><input type=\"checkbox\" id=\"view" << shown << "\"><label for=\"view" << shown << "\"><img alt=\""
          << escapeHtml(fileName(frame.image)) << "\" src=\"" << source << "\"></label><br><small>" << escapeHtml(own) << "</small></div>";
    ++shown;
  }
  s << "<h2>Frame views</h2>\n<p>Click a frame for its full view. " << escapeHtml(legend) << "</p>\n<div class=\"row\">" << views.str();
  s << "</div>\n";
  const int processed = static_cast<int>(std::count_if(run.frames.begin(), run.frames.end(), imageOnDisk));
  if (processed > shown) s << "<p>The first " << shown << " of " << processed << " frames are shown.</p>\n";
  return s.str();
}

std::string frameSection(const RunResult& run) { return run.simulate ? renderedFrameSection(run) : photographFrameSection(run); }

std::string summaryParagraph(const RunResult& run) {
  const RunSummary& summary = run.summary;
  const RunTimings& t = run.timings;
  std::ostringstream s;
  s << "<h1>starcal report</h1>\n<p>" << (run.simulate ? "Sensor" : "Camera") << " <code>" << escapeHtml(summary.sensor) << "</code>, " << summary.frames << " frames, "
    << summary.frames_identified << " identified, " << summary.failures.size() << " could not be processed. Wall time "
    << fixed(t.wall_s, 2) << " s, CPU time " << fixed(t.process_cpu_s, 2) << " s.</p>\n";
  if (summary.calibrations_combined_from_shards > 0) {
    s << "<p>Merged from " << summary.calibrations_combined_from_shards
      << " shards without reading their frames: the counts, medians and <code>frames.csv</code> are the frames' own, the "
         "calibrations are the shards' fits combined through their normal equations. The frames, their plots and their "
         "times are in the shard folders and their reports.</p>\n";
    return s.str();
  }
  if (!run.simulate) return s.str();  // a photographer's report: the times are in timings.json
  s << "<table><tr><th>stage</th><th>time (s, wall clock per frame, summed over frames; frames run " << t.threads
    << " at a time)</th></tr>\n";
  const std::pair<const char*, double> stages[] = {{"render or load, and write", t.render_or_load_and_write_s},
                                                   {"detect", t.detect_s},
                                                   {"identify", t.identify_s},
                                                   {"calibrate (once, not per frame)", t.calibrate_s}};
  for (const auto& [stage, seconds] : stages) s << "<tr><td>" << stage << "</td><td>" << fixed(seconds, 3) << "</td></tr>\n";
  s << "</table>\n";
  return s.str();
}

// Photographs, in the order a photographer asks: where each frame points, the calibration with
// its uncertainty in px, which frames failed and why, the frames; then, folded, the paper's fits
// beside the recommended one and the residual plots.
std::string photographReport(const RunResult& run) {
  std::ostringstream s;
  s << summaryParagraph(run) << framesTable(run, run.folder ? run.folder->dir() : std::string());
  s << "<h2>Calibration</h2>\n";
  if (run.summary.calibrations.empty()) {
    s << "<p>Nothing to calibrate: no frame was identified.</p>\n";
  } else {
    s << recommendedCalibration(run);
  }
  s << notIdentifiedTable(run) << frameSection(run);
  if (!run.summary.calibrations.empty()) {
    s << "<details><summary>All five fits (the joint model and the paper's four) and their residuals</summary>\n"
      << calibrationSection(run) << "</details>\n";
  }
  return s.str() + distortionSection(run);
}

}  // namespace

std::string runReportHtml(const RunResult& run) {
  std::ostringstream s;
  s << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>starcal report</title>\n<style>\n"
       "body{font-family:sans-serif;margin:24px;max-width:1200px;color:#222}h1{font-size:22px}h2{font-size:18px;"
       "border-bottom:1px solid #ccc;padding-top:10px}table{border-collapse:collapse;margin:8px 0;font-size:13px}"
       "td,th{border:1px solid #bbb;padding:3px 7px;text-align:right}th{background:#eee}.row{display:flex;flex-wrap:wrap;"
       "gap:12px}svg.plot{background:#fff;border:1px solid #ddd}.view{width:210px}.view:has(input:checked){width:650px}.view input{display:none}"
       ".view img{width:200px;cursor:zoom-in}.view input:checked+label img{width:640px;cursor:zoom-out}\n</style></head><body>\n";
  if (run.simulate) {
    s << summaryParagraph(run) << detectionSection(run) << identificationSection(run) << calibrationSection(run) << table2Section(run)
      << distortionSection(run) << frameSection(run);
  } else {
    s << photographReport(run);
  }
  s << "</body></html>\n";
  return s.str();
}

}  // namespace starcal
