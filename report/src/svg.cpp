#include "svg.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace starcal {
namespace {

constexpr double kLeft = 62, kRight = 16, kTop = 30, kBottom = 46;

std::string number(double v) {
  char text[32];
  if (v != 0 && (std::abs(v) < 1e-3 || std::abs(v) >= 1e5)) {
    std::snprintf(text, sizeof text, "%.1e", v);
  } else {
    std::snprintf(text, sizeof text, "%.4g", v);
  }
  return text;
}

// About five round tick values covering [low, high]; whole numbers only for counts.
std::vector<double> ticks(double low, double high, bool integers = false) {
  const double span = high - low;
  if (!(span > 0)) return {low};
  const double raw = span / 5.0;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  double step = magnitude;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * magnitude >= raw) {
      step = m * magnitude;
      break;
    }
  }
  if (integers) step = std::max(1.0, std::round(step));
  std::vector<double> out;
  for (double t = std::ceil(low / step) * step; t <= high + 1e-9 * span; t += step) out.push_back(std::abs(t) < 1e-12 * span ? 0.0 : t);
  return out;
}

// 1, 2, 5 times the powers of ten within [low, high] (low > 0); the powers alone over more than
// three decades.
std::vector<double> logTicks(double low, double high) {
  std::vector<double> out;
  const std::vector<double> multiples = high / low > 1e3 ? std::vector<double>{1.0} : std::vector<double>{1.0, 2.0, 5.0};
  for (double d = std::pow(10.0, std::floor(std::log10(low))); d <= high; d *= 10) {
    for (double m : multiples) {
      if (m * d >= low && m * d <= high) out.push_back(m * d);
    }
  }
  return out;
}

// Where `value` falls between low (0) and high (1), on a linear or a log scale.
double fraction(double value, double low, double high, bool log_scale) {
  if (log_scale) return (std::log10(value) - std::log10(low)) / (std::log10(high) - std::log10(low));
  return (value - low) / (high - low);
}

}  // namespace

SvgPlot::SvgPlot(std::string title, std::string x_label, std::string y_label, double width, double height)
    : title_(std::move(title)), x_label_(std::move(x_label)), y_label_(std::move(y_label)), width_(width), height_(height) {}

void SvgPlot::setRange(double x0, double x1, double y0, double y1) {
  x0_ = x0;
  x1_ = x1;
  y0_ = y0;
  y1_ = y1;
  fixed_range_ = true;
}

void SvgPlot::include(double x, double y) {
  if (fixed_range_ || !std::isfinite(x) || !std::isfinite(y)) return;
  if ((log_x_ && x <= 0) || (log_y_ && y <= 0)) return;
  x0_ = std::min(x0_, x);
  x1_ = std::max(x1_, x);
  y0_ = std::min(y0_, y);
  y1_ = std::max(y1_, y);
}

void SvgPlot::points(const std::vector<std::pair<double, double>>& xy, const std::string& colour, double radius,
                     const std::string& label) {
  Item item{"points", colour, label, {}, {}, {}, {}, radius, false};
  for (auto [x, y] : xy) {
    item.a.push_back(x);
    item.b.push_back(y);
    include(x, y);
  }
  items_.push_back(item);
}

void SvgPlot::line(const std::vector<std::pair<double, double>>& xy, const std::string& colour, bool dashed,
                   const std::string& label) {
  Item item{"line", colour, label, {}, {}, {}, {}, 1.5, dashed};
  for (auto [x, y] : xy) {
    item.a.push_back(x);
    item.b.push_back(y);
    include(x, y);
  }
  items_.push_back(item);
}

void SvgPlot::histogram(const std::vector<double>& edges, const std::vector<double>& counts, const std::string& colour,
                        const std::string& label) {
  integer_y_ = true;
  Item item{"bars", colour, label, edges, counts, {}, {}, 1.0, false};
  for (std::size_t i = 0; i + 1 < edges.size() && i < counts.size(); ++i) {
    include(edges[i], 0.0);
    include(edges[i + 1], counts[i]);
  }
  items_.push_back(item);
}

void SvgPlot::errorBars(const std::vector<std::pair<double, double>>& xy, const std::vector<double>& errors,
                        const std::string& colour, const std::string& label) {
  Item item{"errorbars", colour, label, {}, {}, errors, {}, 3.0, false};
  for (std::size_t i = 0; i < xy.size(); ++i) {
    item.a.push_back(xy[i].first);
    item.b.push_back(xy[i].second);
    include(xy[i].first, xy[i].second - errors[i]);
    include(xy[i].first, xy[i].second + errors[i]);
  }
  items_.push_back(item);
}

void SvgPlot::arrows(const std::vector<Arrow>& arrows, const std::string& colour, const std::string& label) {
  Item item{"arrows", colour, label, {}, {}, {}, {}, 1.0, false};
  for (const auto& a : arrows) {
    item.a.push_back(a.x);
    item.b.push_back(a.y);
    item.c.push_back(a.dx);
    item.d.push_back(a.dy);
    include(a.x, a.y);
    include(a.x + a.dx, a.y + a.dy);
  }
  items_.push_back(item);
}

double SvgPlot::px(double x) const {
  return kLeft + (width_ - kLeft - kRight) * fraction(x, x0_, x1_, log_x_);
}

double SvgPlot::py(double y) const {
  const double plot_h = height_ - kTop - kBottom;
  const double f = fraction(y, y0_, y1_, log_y_);
  return flip_y_ ? kTop + plot_h * f : kTop + plot_h * (1.0 - f);
}

bool SvgPlot::drawable(double x, double y) const { return (!log_x_ || x > 0) && (!log_y_ || y > 0); }

// The range to draw: never empty, padded a little in y, square pixels when asked.
SvgPlot SvgPlot::withDrawnRange() const {
  SvgPlot copy = *this;
  if (!(copy.x1_ > copy.x0_)) {
    copy.x0_ = log_x_ ? copy.x0_ / 10 : copy.x0_ - 1;
    copy.x1_ = log_x_ ? copy.x1_ * 10 : copy.x1_ + 1;
  }
  if (!(copy.y1_ > copy.y0_)) {
    copy.y0_ = log_y_ ? copy.y0_ / 10 : copy.y0_ - 1;
    copy.y1_ = log_y_ ? copy.y1_ * 10 : copy.y1_ + 1;
  }
  if (!fixed_range_ && log_y_) {
    const double pad = std::pow(copy.y1_ / copy.y0_, 0.04);
    copy.y0_ /= pad;
    copy.y1_ *= pad;
  } else if (!fixed_range_) {
    const double pad = 0.04 * (copy.y1_ - copy.y0_);
    copy.y0_ -= pad;
    copy.y1_ += pad;
  }
  if (equal_aspect_) {
    const double plot_w = width_ - kLeft - kRight, plot_h = height_ - kTop - kBottom;
    const double scale = std::max((copy.x1_ - copy.x0_) / plot_w, (copy.y1_ - copy.y0_) / plot_h);
    const double cx = 0.5 * (copy.x0_ + copy.x1_), cy = 0.5 * (copy.y0_ + copy.y1_);
    copy.x0_ = cx - 0.5 * scale * plot_w;
    copy.x1_ = cx + 0.5 * scale * plot_w;
    copy.y0_ = cy - 0.5 * scale * plot_h;
    copy.y1_ = cy + 0.5 * scale * plot_h;
  }
  return copy;
}

std::string SvgPlot::axesSvg() const {
  std::ostringstream s;
  const double left = kLeft, right = width_ - kRight, top = kTop, bottom = height_ - kBottom;
  s << "<rect x=\"" << left << "\" y=\"" << top << "\" width=\"" << right - left << "\" height=\"" << bottom - top
    << "\" fill=\"none\" stroke=\"#444\"/>\n";
  s << xTicksSvg();
  for (double t : log_y_ ? logTicks(y0_, y1_) : ticks(y0_, y1_, integer_y_)) {
    const double y = py(t);
    s << "<line x1=\"" << left - 4 << "\" y1=\"" << y << "\" x2=\"" << left << "\" y2=\"" << y << "\" stroke=\"#444\"/>"
      << "<text x=\"" << left - 6 << "\" y=\"" << y + 4 << "\" text-anchor=\"end\">" << number(t) << "</text>\n";
  }
  // A log axis says so in its label: tick labels 1, 10, 100 alone do not.
  const std::string log_scale = " (log scale)";
  s << "<text x=\"" << (left + right) / 2 << "\" y=\"" << height_ - 8 << "\" text-anchor=\"middle\">"
    << escapeHtml(x_label_ + (log_x_ ? log_scale : "")) << "</text>\n";
  s << "<text transform=\"translate(14," << (top + bottom) / 2 << ") rotate(-90)\" text-anchor=\"middle\">"
    << escapeHtml(y_label_ + (log_y_ ? log_scale : "")) << "</text>\n";
  return s.str();
}

// Numbers under the x axis, or the categories' names (in two lines at " / ").
std::string SvgPlot::xTicksSvg() const {
  std::ostringstream s;
  const double bottom = height_ - kBottom;
  const auto tick = [&](double x) {
    s << "<line x1=\"" << x << "\" y1=\"" << bottom << "\" x2=\"" << x << "\" y2=\"" << bottom + 4 << "\" stroke=\"#444\"/>";
  };
  if (!x_categories_.empty()) {
    for (std::size_t k = 0; k < x_categories_.size(); ++k) {
      const double x = px(static_cast<double>(k));
      tick(x);
      const std::string& name = x_categories_[k];
      const auto split = name.find(" / ");
      s << "<text x=\"" << x << "\" y=\"" << bottom + 15 << "\" text-anchor=\"middle\" font-size=\"10\">"
        << escapeHtml(name.substr(0, split)) << "</text>";
      if (split != std::string::npos) {
        s << "<text x=\"" << x << "\" y=\"" << bottom + 26 << "\" text-anchor=\"middle\" font-size=\"10\">"
          << escapeHtml(name.substr(split + 3)) << "</text>";
      }
      s << "\n";
    }
    return s.str();
  }
  for (double t : log_x_ ? logTicks(x0_, x1_) : ticks(x0_, x1_)) {
    const double x = px(t);
    tick(x);
    s << "<text x=\"" << x << "\" y=\"" << bottom + 16 << "\" text-anchor=\"middle\">" << number(t) << "</text>\n";
  }
  return s.str();
}

std::string SvgPlot::itemSvg(const Item& item) const {
  std::ostringstream s;
  if (item.kind == "points") {
    for (std::size_t i = 0; i < item.a.size(); ++i) {
      if (!drawable(item.a[i], item.b[i])) continue;
      s << "<circle cx=\"" << px(item.a[i]) << "\" cy=\"" << py(item.b[i]) << "\" r=\"" << item.size << "\" fill=\""
        << item.colour << "\" fill-opacity=\"0.6\"/>";
    }
  } else if (item.kind == "line") {
    s << "<polyline fill=\"none\" stroke=\"" << item.colour << "\" stroke-width=\"1.5\""
      << (item.dashed ? " stroke-dasharray=\"5,3\"" : "") << " points=\"";
    for (std::size_t i = 0; i < item.a.size(); ++i) s << px(item.a[i]) << "," << py(item.b[i]) << " ";
    s << "\"/>";
  } else if (item.kind == "bars") {
    for (std::size_t i = 0; i + 1 < item.a.size() && i < item.b.size(); ++i) {
      const double x = px(item.a[i]), w = px(item.a[i + 1]) - x;
      const double y = py(item.b[i]), base = py(0.0);
      s << "<rect x=\"" << x << "\" y=\"" << std::min(y, base) << "\" width=\"" << std::max(0.5, w - 0.5) << "\" height=\""
        << std::abs(base - y) << "\" fill=\"" << item.colour << "\" fill-opacity=\"0.55\"/>";
    }
  } else if (item.kind == "errorbars") {
    for (std::size_t i = 0; i < item.a.size(); ++i) {
      const double x = px(item.a[i]);
      s << "<line x1=\"" << x << "\" y1=\"" << py(item.b[i] - item.c[i]) << "\" x2=\"" << x << "\" y2=\""
        << py(item.b[i] + item.c[i]) << "\" stroke=\"" << item.colour << "\"/>"
        << "<circle cx=\"" << x << "\" cy=\"" << py(item.b[i]) << "\" r=\"3\" fill=\"" << item.colour << "\"/>";
    }
  } else if (item.kind == "arrows") {
    for (std::size_t i = 0; i < item.a.size(); ++i) {
      const double x0 = px(item.a[i]), y0 = py(item.b[i]);
      const double x1 = px(item.a[i] + item.c[i]), y1 = py(item.b[i] + item.d[i]);
      const double angle = std::atan2(y1 - y0, x1 - x0);
      s << "<line x1=\"" << x0 << "\" y1=\"" << y0 << "\" x2=\"" << x1 << "\" y2=\"" << y1 << "\" stroke=\"" << item.colour
        << "\" stroke-width=\"1.2\"/><polygon fill=\"" << item.colour << "\" points=\"" << x1 << "," << y1 << " "
        << x1 - 5 * std::cos(angle - 0.4) << "," << y1 - 5 * std::sin(angle - 0.4) << " " << x1 - 5 * std::cos(angle + 0.4)
        << "," << y1 - 5 * std::sin(angle + 0.4) << "\"/>";
    }
  }
  return s.str() + "\n";
}

// The legend in rows under the plot, where it covers no data; `height` gets the rows' height.
std::string SvgPlot::legendSvg(double* height) const {
  std::ostringstream s;
  constexpr double kRow = 15, kCharWidth = 6.2, kGap = 18;
  double x = kLeft, row = 0;
  bool any = false;
  for (const auto& item : items_) {
    if (item.label.empty()) continue;
    const double entry_width = 14 + kCharWidth * static_cast<double>(item.label.size()) + kGap;
    if (any && x + entry_width > width_ - kRight) {
      x = kLeft;
      ++row;
    }
    const double y = height_ + kRow * row;
    s << "<rect x=\"" << x << "\" y=\"" << y << "\" width=\"10\" height=\"10\" fill=\"" << item.colour << "\"/><text x=\""
      << x + 14 << "\" y=\"" << y + 9 << "\">" << escapeHtml(item.label) << "</text>\n";
    x += entry_width;
    any = true;
  }
  *height = any ? kRow * (row + 1) + 4 : 0.0;
  return s.str();
}

std::string SvgPlot::render() const {
  const SvgPlot drawn = withDrawnRange();
  const double left = kLeft, right = width_ - kRight, top = kTop, bottom = height_ - kBottom;
  double legend_height = 0.0;
  const std::string legend = legendSvg(&legend_height);
  const double total_height = height_ + legend_height;
  std::ostringstream s;
  s << "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"plot\" width=\"" << width_ << "\" height=\"" << total_height
    << "\" viewBox=\"0 0 " << width_ << " " << total_height << "\" font-family=\"sans-serif\" font-size=\"11\">\n";
  s << "<text x=\"" << width_ / 2 << "\" y=\"16\" text-anchor=\"middle\" font-size=\"13\" font-weight=\"bold\">"
    << escapeHtml(title_) << "</text>\n";
  s << drawn.axesSvg();
  // Items are clipped to the plot area.
  s << "<svg x=\"" << left << "\" y=\"" << top << "\" width=\"" << right - left << "\" height=\"" << bottom - top
    << "\" overflow=\"hidden\"><g transform=\"translate(" << -left << "," << -top << ")\">\n";
  for (const auto& item : items_) s << drawn.itemSvg(item);
  s << "</g></svg>\n" << legend << "</svg>\n";
  return s.str();
}

std::string escapeHtml(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '&': out += "&amp;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string base64(const std::vector<unsigned char>& bytes) {
  static const char* alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    const unsigned v = (bytes[i] << 16) | ((i + 1 < bytes.size() ? bytes[i + 1] : 0) << 8) | (i + 2 < bytes.size() ? bytes[i + 2] : 0);
    out += alphabet[(v >> 18) & 63];
    out += alphabet[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? alphabet[(v >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? alphabet[v & 63] : '=';
  }
  return out;
}

}  // namespace starcal
