#include "client/plot_command.h"

#include <stb/stb_easy_font.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace autorig::client {
namespace {

struct Rgb {
  std::uint8_t r, g, b;
};

class Canvas {
 public:
  Canvas(int w, int h) : w_(w), h_(h), rgb_(static_cast<std::size_t>(w) * h * 3, 255) {}
  void set(int x, int y, Rgb c) {
    if (x < 0 || y < 0 || x >= w_ || y >= h_) return;
    auto* p = &rgb_[(static_cast<std::size_t>(y) * w_ + x) * 3];
    p[0] = c.r, p[1] = c.g, p[2] = c.b;
  }
  void rect(int x0, int y0, int x1, int y1, Rgb c) {
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) set(x, y, c);
  }
  void line(double x0, double y0, double x1, double y1, Rgb c, int thick) {
    const int steps = std::max(1, static_cast<int>(std::ceil(std::max(std::abs(x1 - x0), std::abs(y1 - y0)))));
    for (int i = 0; i <= steps; ++i) {
      const double t = static_cast<double>(i) / steps;
      const int x = static_cast<int>(std::lround(x0 + t * (x1 - x0))), y = static_cast<int>(std::lround(y0 + t * (y1 - y0)));
      rect(x - thick / 2, y - thick / 2, x - thick / 2 + thick, y - thick / 2 + thick, c);
    }
  }
  void text(int x, int y, const std::string& s, int scale, Rgb c) {
    std::vector<char> buf(std::max<std::size_t>(1024, s.size() * 300));
    std::string copy = s;
    const int quads = stb_easy_font_print(0, 0, copy.data(), nullptr, buf.data(), static_cast<int>(buf.size()));
    for (int q = 0; q < quads; ++q) {
      const float* v = reinterpret_cast<const float*>(buf.data() + q * 64);  // 4 vertices × 16 bytes
      rect(x + static_cast<int>(v[0] * scale), y + static_cast<int>(v[1] * scale), x + static_cast<int>(v[8] * scale),
           y + static_cast<int>(v[9] * scale), c);
    }
  }
  Image take() { return {w_, h_, std::move(rgb_)}; }

 private:
  int w_, h_;
  std::vector<std::uint8_t> rgb_;
};

struct Line {
  const std::vector<std::pair<double, double>>* points;
  Rgb colour;
  int thick;
  std::string label;
};

std::string number(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

void draw_panel(Canvas& cv, int x0, int y0, int w, int h, const std::string& title, const std::vector<Line>& lines) {
  const int left = 60, right = 12, top = 26, bottom = 28;
  const int px0 = x0 + left, px1 = x0 + w - right, py0 = y0 + top, py1 = y0 + h - bottom;
  double xmin = std::numeric_limits<double>::infinity(), xmax = -xmin, ymin = xmin, ymax = -xmin;
  for (const auto& l : lines)
    for (const auto& [x, y] : *l.points) {
      xmin = std::min(xmin, x), xmax = std::max(xmax, x);
      ymin = std::min(ymin, y), ymax = std::max(ymax, y);
    }
  cv.text(x0 + left, y0 + 6, title, 2, {20, 20, 20});
  cv.rect(px0, py0, px1, py0 + 1, {170, 170, 170});
  cv.rect(px0, py1, px1, py1 + 1, {90, 90, 90});
  cv.rect(px0, py0, px0 + 1, py1, {90, 90, 90});
  cv.rect(px1, py0, px1 + 1, py1, {170, 170, 170});
  if (!(xmin <= xmax)) {
    cv.text(px0 + 10, (py0 + py1) / 2, "no data", 2, {150, 150, 150});
    return;
  }
  const bool log_y = ymin > 0 && ymax / ymin > 20;
  auto fy = [&](double y) { return log_y ? std::log10(y) : y; };
  double lo = fy(ymin), hi = fy(ymax);
  if (hi - lo < 1e-12) lo -= 0.5 * (std::abs(lo) + 1e-3), hi += 0.5 * (std::abs(hi) + 1e-3);
  if (xmax - xmin < 1e-12) xmin -= 1, xmax += 1;
  auto sx = [&](double x) { return px0 + (x - xmin) / (xmax - xmin) * (px1 - px0); };
  auto sy = [&](double y) { return py1 - (fy(y) - lo) / (hi - lo) * (py1 - py0); };
  cv.text(x0 + 2, py0 - 2, number(log_y ? std::pow(10, hi) : hi), 1, {60, 60, 60});
  cv.text(x0 + 2, py1 - 6, number(log_y ? std::pow(10, lo) : lo), 1, {60, 60, 60});
  cv.text(px0, py1 + 6, "step " + number(xmin), 1, {60, 60, 60});
  cv.text(px1 - 60, py1 + 6, number(xmax), 1, {60, 60, 60});
  if (log_y) cv.text(px1 - 40, py0 + 4, "log y", 1, {120, 120, 120});
  int legend = 0;
  for (const auto& l : lines) {
    const auto& p = *l.points;
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (p.size() == 1) cv.rect(static_cast<int>(sx(p[0].first)) - 2, static_cast<int>(sy(p[0].second)) - 2,
                                 static_cast<int>(sx(p[0].first)) + 3, static_cast<int>(sy(p[0].second)) + 3, l.colour);
      if (i > 0) cv.line(sx(p[i - 1].first), sy(p[i - 1].second), sx(p[i].first), sy(p[i].second), l.colour, l.thick);
    }
    if (!l.label.empty() && !p.empty()) {
      cv.rect(px1 - 150, py0 + 8 + 14 * legend, px1 - 138, py0 + 16 + 14 * legend, l.colour);
      cv.text(px1 - 132, py0 + 6 + 14 * legend, l.label + " " + number(p.back().second), 1, {40, 40, 40});
      ++legend;
    }
  }
}

}  // namespace

Image render_curves(const train::Curves& curves, int width) {
  static const std::vector<std::pair<double, double>> kEmpty;
  auto get = [&](const std::string& k) -> const std::vector<std::pair<double, double>>& {
    const auto it = curves.series.find(k);
    return it == curves.series.end() ? kEmpty : it->second;
  };
  std::vector<std::pair<std::string, std::vector<Line>>> panels;
  panels.push_back({"training loss", {{&get("train/loss"), {150, 180, 230}, 1, "step"},
                                      {&get("epoch/train/loss"), {20, 60, 170}, 3, "epoch mean"}}});
  for (const auto& [name, points] : curves.series) {
    if (!name.starts_with("validation/") || name == "validation/characters") continue;
    panels.push_back({name, {{&points, {200, 60, 30}, 2, "validation"}}});
  }
  panels.push_back({"learning rate", {{&get("train/lr"), {40, 140, 60}, 2, ""}}});
  const int cols = 2, pw = width / cols, ph = pw * 3 / 5;
  const int rows = static_cast<int>((panels.size() + cols - 1) / cols);
  Canvas cv(width, rows * ph);
  for (std::size_t i = 0; i < panels.size(); ++i)
    draw_panel(cv, static_cast<int>(i % cols) * pw, static_cast<int>(i / cols) * ph, pw, ph, panels[i].first,
               panels[i].second);
  return cv.take();
}

int run_plot(const std::vector<std::string>& args) {
  std::string log, out;
  int width = 1000;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if ((a == "-o" || a == "--out") && i + 1 < args.size()) out = args[++i];
    else if (a == "--width" && i + 1 < args.size()) width = std::max(200, std::atoi(args[++i].c_str()));
    else if (!a.starts_with("-") && log.empty()) log = a;
    else throw std::invalid_argument("usage: rigctl plot LOG.jsonl -o OUT.png [--width W]");
  }
  if (log.empty() || out.empty()) throw std::invalid_argument("usage: rigctl plot LOG.jsonl -o OUT.png [--width W]");
  std::ifstream in(log);
  if (!in) {
    std::fprintf(stderr, "rigctl plot: cannot read %s (a run's DIR/metrics.jsonl)\n", log.c_str());
    return 1;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  const train::Curves curves = train::read_curves(ss.str());
  if (curves.bad_lines > 0) std::fprintf(stderr, "rigctl plot: skipped %d lines that are not log records\n", curves.bad_lines);
  if (!write_png(out, render_curves(curves, width))) {
    std::fprintf(stderr, "rigctl plot: cannot write %s\n", out.c_str());
    return 1;
  }
  std::printf("%s\n", out.c_str());
  return 0;
}

}  // namespace autorig::client
