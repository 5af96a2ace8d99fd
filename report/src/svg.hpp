#pragma once
// A small SVG chart writer for the self-contained report (no scripts, no network).
#include <string>
#include <utility>
#include <vector>

namespace starcal {

class SvgPlot {
 public:
  SvgPlot(std::string title, std::string x_label, std::string y_label, double width = 560, double height = 340);
  void setRange(double x0, double x1, double y0, double y1);
  void setLogX(bool log_x) { log_x_ = log_x; }
  void setLogY(bool log_y) { log_y_ = log_y; }  // values <= 0 are left out
  void points(const std::vector<std::pair<double, double>>& xy, const std::string& colour, double radius = 1.6,
              const std::string& label = "");
  void line(const std::vector<std::pair<double, double>>& xy, const std::string& colour, bool dashed = false,
            const std::string& label = "");
  // Histogram: bins[i] covers [edges[i], edges[i+1]).
  void histogram(const std::vector<double>& edges, const std::vector<double>& counts, const std::string& colour,
                 const std::string& label = "");
  void errorBars(const std::vector<std::pair<double, double>>& xy, const std::vector<double>& errors,
                 const std::string& colour, const std::string& label = "");
  struct Arrow {
    double x, y, dx, dy;
  };
  void arrows(const std::vector<Arrow>& arrows, const std::string& colour, const std::string& label = "");
  // The x axis names its ticks: category k at x = k ("joint / all"; " / " breaks the line).
  void setXCategories(std::vector<std::string> names) { x_categories_ = std::move(names); }
  void equalAspect() { equal_aspect_ = true; }
  void flipY() { flip_y_ = true; }  // image coordinates: y grows downwards
  std::string render() const;

 private:
  struct Item {
    std::string kind, colour, label;
    std::vector<double> a, b, c, d;
    double size = 1.0;
    bool dashed = false;
  };
  void include(double x, double y);
  bool drawable(double x, double y) const;
  SvgPlot withDrawnRange() const;
  std::string axesSvg() const;
  std::string itemSvg(const Item& item) const;
  std::string xTicksSvg() const;
  std::string legendSvg(double* height) const;
  double px(double x) const;
  double py(double y) const;
  std::string title_, x_label_, y_label_;
  double width_, height_;
  double x0_ = 1e300, x1_ = -1e300, y0_ = 1e300, y1_ = -1e300;
  bool fixed_range_ = false, log_x_ = false, log_y_ = false, equal_aspect_ = false, flip_y_ = false;
  bool integer_y_ = false;  // counts (histograms): no fractional ticks
  std::vector<std::string> x_categories_;
  std::vector<Item> items_;
};

std::string escapeHtml(const std::string& text);
std::string base64(const std::vector<unsigned char>& bytes);

}  // namespace starcal
