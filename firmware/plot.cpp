// svla executive — SVG plots of a trace. See plot.h.
#include "firmware/plot.h"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "kernels/base/svg_writer.h"

namespace svla::firmware {
namespace {

struct Sample {
    double t;
    std::string state;
    double q_cmd[7], q_meas[7], ee_cmd[3], ee_meas[3], g_cmd, g_meas;
};
struct Mark {
    double t;
    std::string kind, state, text;
};
struct Trace {
    std::vector<Sample> samples;
    std::vector<Mark> events;
    double box_min[3] = {NAN, NAN, NAN}, box_max[3] = {NAN, NAN, NAN};
    std::string robot = "?";
};

// Splits one CSV line; the last field may be quoted with doubled quotes.
std::vector<std::string> split_csv(const std::string& line) {
    std::vector<std::string> out;
    std::string cur;
    bool quoted = false;
    for (std::size_t i = 0; i < line.size(); ++i) {
        const char ch = line[i];
        if (quoted) {
            if (ch == '"') {
                if (i + 1 < line.size() && line[i + 1] == '"') cur += '"', ++i;
                else quoted = false;
            } else {
                cur += ch;
            }
        } else if (ch == '"') {
            quoted = true;
        } else if (ch == ',') {
            out.push_back(cur);
            cur.clear();
        } else {
            cur += ch;
        }
    }
    out.push_back(cur);
    return out;
}

Result<Trace> read_trace(const std::string& path) {
    std::ifstream in(path);
    if (!in) return Error::make(ErrorCode::kNotFound, "trace '%s': cannot open it", path.c_str());
    Trace tr;
    std::string line;
    int line_no = 0;
    bool header = false;
    while (std::getline(in, line)) {
        ++line_no;
        if (line.empty()) continue;
        if (line[0] == '#') {
            const char* w = std::strstr(line.c_str(), "workspace ");
            if (w) std::sscanf(w, "workspace %lf %lf %lf %lf %lf %lf", &tr.box_min[0], &tr.box_min[1], &tr.box_min[2], &tr.box_max[0],
                               &tr.box_max[1], &tr.box_max[2]);
            const char* r = std::strstr(line.c_str(), "robot ");
            if (r) {
                char name[16] = {};
                if (std::sscanf(r, "robot %15[^;]", name) == 1) tr.robot = name;
            }
            continue;
        }
        if (!header) {
            if (line.rfind("t_s,kind,", 0) != 0) return Error::make(ErrorCode::kCorrupt, "trace '%s':%d: not an svla-run trace header", path.c_str(), line_no);
            header = true;
            continue;
        }
        const std::vector<std::string> f = split_csv(line);
        if (f.size() != 27) return Error::make(ErrorCode::kCorrupt, "trace '%s':%d: %zu fields, expected 27", path.c_str(), line_no, f.size());
        const double t = std::atof(f[0].c_str());
        if (f[1] == "sample") {
            Sample s;
            s.t = t;
            s.state = f[2];
            for (int j = 0; j < 7; ++j) s.q_cmd[j] = std::atof(f[4 + j].c_str()), s.q_meas[j] = std::atof(f[11 + j].c_str());
            for (int i = 0; i < 3; ++i) s.ee_cmd[i] = std::atof(f[18 + i].c_str()), s.ee_meas[i] = std::atof(f[21 + i].c_str());
            s.g_cmd = std::atof(f[24].c_str());
            s.g_meas = std::atof(f[25].c_str());
            tr.samples.push_back(s);
        } else {
            tr.events.push_back({t, f[1], f[2], f[26]});
        }
    }
    if (tr.samples.empty()) return Error::make(ErrorCode::kCorrupt, "trace '%s': no samples", path.c_str());
    return tr;
}

const char* state_colour(const std::string& s) {
    if (s == "RUNNING") return "#cfe8cf";
    if (s == "HOLD") return "#fff0b3";
    if (s == "HOMING") return "#d6e4f5";
    if (s == "READY") return "#e6e6e6";
    if (s == "FAULT") return "#f5b7b1";
    if (s == "ESTOP") return "#e74c3c";
    return "#ffffff";
}

// One figure of stacked panels sharing the time axis.
class Figure {
public:
    static constexpr double kLeft = 80, kRight = 20, kTop = 64, kPanel = 120, kGap = 28, kWidth = 1100;
    Figure(const std::string& title, int panels, double t0, double t1)
        : panels_(panels), t0_(t0), t1_(t1 > t0 ? t1 : t0 + 1), svg_(kWidth, height(), "font-family=\"sans-serif\"") {
        svg_.rect(0, 0, kWidth, height(), "white");
        svg_.text(kLeft, 22, 16, title, kBold);
    }

    double height() const { return kTop + panels_ * (kPanel + kGap) + 40; }
    double x(double t) const { return kLeft + (t - t0_) / (t1_ - t0_) * (kWidth - kLeft - kRight); }

    // The legend under the title (before any panel), in lines of at most ~150 characters, broken at "; ".
    void legend(const std::string& text) {
        std::string rest = text;
        double y = 36;
        while (!rest.empty()) {
            std::size_t cut = rest.size() <= 150 ? rest.size() : rest.rfind("; ", 150);
            if (cut == std::string::npos || cut == 0) cut = std::min<std::size_t>(rest.size(), 150);
            svg_.text(kLeft, y, 10, rest.substr(0, cut), "fill=\"#333\"");
            rest = cut < rest.size() ? rest.substr(std::min(rest.size(), cut + 2)) : "";
            y += 12;
        }
    }

    // Panel p with y range [lo, hi].
    void panel(int p, const char* label, double lo, double hi, const Trace& tr) {
        if (!(hi > lo)) hi = lo + 1e-3;
        const double pad = 0.06 * (hi - lo);
        lo_[p] = lo - pad, hi_[p] = hi + pad;
        const double top = kTop + p * (kPanel + kGap);
        // State bands.
        std::size_t i = 0;
        while (i < tr.samples.size()) {
            std::size_t k = i;
            while (k + 1 < tr.samples.size() && tr.samples[k + 1].state == tr.samples[i].state) ++k;
            const double xa = x(tr.samples[i].t), xb = x(k + 1 < tr.samples.size() ? tr.samples[k + 1].t : tr.samples[k].t);
            svg_.rect(xa, top, std::max(0.5, xb - xa), kPanel, state_colour(tr.samples[i].state));
            i = k + 1;
        }
        svg_.rect(kLeft, top, kWidth - kLeft - kRight, kPanel, "none", "stroke=\"#888\"");
        char buf[64];
        for (int g = 0; g <= 4; ++g) {
            const double v = lo_[p] + (hi_[p] - lo_[p]) * g / 4.0;
            const double yy = y(p, v);
            std::snprintf(buf, sizeof buf, "%.4g", v);
            svg_.line(kLeft, yy, kWidth - kRight, yy, "#ccc", "stroke-width=\"0.5\"");
            svg_.text(kLeft - 6, yy + 4, 10, buf, "text-anchor=\"end\"");
        }
        svg_.text(kLeft + 6, top + 14, 12, label, kBold);
        // Time axis labels under every panel.
        const double step = nice_step((t1_ - t0_) / 10);
        for (double t = std::ceil(t0_ / step) * step; t <= t1_ + 1e-9; t += step) {
            std::snprintf(buf, sizeof buf, "%g", std::round(t / step) * step);
            svg_.text(x(t), top + kPanel + 12, 9, buf, "text-anchor=\"middle\"");
        }
    }
    double y(int p, double v) const {
        const double top = kTop + p * (kPanel + kGap);
        return top + kPanel - (v - lo_[p]) / (hi_[p] - lo_[p]) * kPanel;
    }
    template <class Fn>
    void series(int p, const Trace& tr, Fn&& value, const char* colour, bool dashed) {
        const std::size_t n = tr.samples.size();
        const std::size_t stride = std::max<std::size_t>(1, n / 3000);
        svg_.polyline_begin(colour, 1.3, dashed ? "4,3" : "");
        for (std::size_t i = 0; i < n; i += stride)
            svg_.point(x(tr.samples[i].t), y(p, std::clamp(value(tr.samples[i]), lo_[p], hi_[p])));
        svg_.polyline_end();
    }
    void hline(int p, double v, const char* colour, const char* label) {
        const double yy = y(p, v);
        svg_.line(kLeft, yy, kWidth - kRight, yy, colour, "stroke-width=\"1\" stroke-dasharray=\"2,2\"");
        svg_.text(kWidth - kRight - 4, yy - 3, 9, label, std::string("text-anchor=\"end\" fill=\"") + colour + "\"");
    }
    void marks(int p, const Trace& tr, bool with_actions) {
        const double top = kTop + p * (kPanel + kGap);
        for (const Mark& m : tr.events) {
            const char* colour = nullptr;
            double len = 6;
            if (m.kind == "action" && with_actions) colour = "#555", len = 5;
            else if (m.kind == "chunk") colour = "#2e86c1", len = 9;
            else if (m.kind == "chunk refused") colour = "#e67e22", len = kPanel;
            else if (m.kind == "policy") colour = "#8e44ad", len = kPanel;
            else if (m.kind == "hal") colour = "#c0392b", len = kPanel;
            else if (m.kind == "transition") colour = "#000", len = kPanel;
            else if (m.kind == "foresight") colour = "#16a085", len = kPanel;  // the planner worker (planner.enabled)
            if (!colour) continue;
            const double xx = x(m.t);
            char title[32];
            std::snprintf(title, sizeof title, "%g s ", m.t);
            svg_.line(xx, top + kPanel, xx, top + kPanel - len, colour,
                      len == kPanel ? "stroke-width=\"0.8\" opacity=\"0.7\"" : "stroke-width=\"1\" opacity=\"0.7\"",
                      title + m.kind + ": " + m.text);
        }
    }

    Status write(const std::string& path) {
        svg_.text((kLeft + kWidth - kRight) / 2, height() - 10, 11, "time [s]", "text-anchor=\"middle\"");
        const std::string doc = svg_.finish();
        std::FILE* f = std::fopen(path.c_str(), "w");
        if (!f) return Error::make(ErrorCode::kIo, "plot '%s': %s", path.c_str(), std::strerror(errno));
        const bool written = std::fwrite(doc.data(), 1, doc.size(), f) == doc.size();
        if (std::fclose(f) != 0 || !written) return Error::make(ErrorCode::kIo, "plot '%s': write failed", path.c_str());
        return Status();
    }

private:
    static constexpr const char* kBold = "font-weight=\"bold\"";
    static double nice_step(double raw) {
        const double p = std::pow(10, std::floor(std::log10(raw)));
        for (double m : {1.0, 2.0, 5.0, 10.0})
            if (m * p >= raw) return m * p;
        return 10 * p;
    }
    int panels_;
    double t0_, t1_;
    double lo_[16] = {}, hi_[16] = {};
    SvgWriter svg_;
};

const char* kStateLegend =
    "bands: HOMING blue, READY grey, RUNNING green, HOLD yellow, FAULT pink, ESTOP red; marks: chunk started (blue), "
    "action step (grey), refused chunk (orange), policy error (purple), HAL error (red), transition (black), foresight (teal, planner.enabled)";

}  // namespace

Result<std::vector<std::string>> render_trace_plots(const std::string& csv, const std::string& dir) {
    SVLA_ASSIGN_OR_RETURN(Trace tr, read_trace(csv));
    if (::mkdir(dir.c_str(), 0755) != 0 && errno != EEXIST)
        return Error::make(ErrorCode::kIo, "plots: cannot create '%s': %s", dir.c_str(), std::strerror(errno));
    const double t0 = tr.samples.front().t, t1 = tr.samples.back().t;
    std::vector<std::string> files;

    Figure joints("svla-run: joint positions [rad], commanded (blue) vs measured (orange, dashed) — " + tr.robot, 7, t0, t1);
    joints.legend(kStateLegend);
    for (int j = 0; j < 7; ++j) {
        double lo = 1e9, hi = -1e9;
        for (const Sample& s : tr.samples) lo = std::min({lo, s.q_cmd[j], s.q_meas[j]}), hi = std::max({hi, s.q_cmd[j], s.q_meas[j]});
        char label[32];
        std::snprintf(label, sizeof label, "joint %d", j + 1);
        joints.panel(j, label, lo, hi, tr);
        joints.series(j, tr, [j](const Sample& s) { return s.q_cmd[j]; }, "#1f77b4", false);
        joints.series(j, tr, [j](const Sample& s) { return s.q_meas[j]; }, "#ff7f0e", true);
        joints.marks(j, tr, j == 0);
    }
    files.push_back(dir + "/joints.svg");
    SVLA_TRY(joints.write(files.back()));

    Figure ee("svla-run: end effector (TCP) position [m] and gripper opening [m]", 4, t0, t1);
    ee.legend(std::string("commanded (blue) vs measured (orange, dashed); red dashes: workspace box. ") + kStateLegend);
    const char* axis[3] = {"x", "y", "z"};
    for (int i = 0; i < 3; ++i) {
        double lo = 1e9, hi = -1e9;
        for (const Sample& s : tr.samples) lo = std::min({lo, s.ee_cmd[i], s.ee_meas[i]}), hi = std::max({hi, s.ee_cmd[i], s.ee_meas[i]});
        const bool box = std::isfinite(tr.box_min[i]);
        if (box) lo = std::min(lo, tr.box_min[i]), hi = std::max(hi, tr.box_max[i]);
        ee.panel(i, axis[i], lo, hi, tr);
        if (box) ee.hline(i, tr.box_min[i], "#c0392b", "box min"), ee.hline(i, tr.box_max[i], "#c0392b", "box max");
        ee.series(i, tr, [i](const Sample& s) { return s.ee_cmd[i]; }, "#1f77b4", false);
        ee.series(i, tr, [i](const Sample& s) { return s.ee_meas[i]; }, "#ff7f0e", true);
        ee.marks(i, tr, false);
    }
    ee.panel(3, "gripper", 0, 0.08, tr);
    ee.series(3, tr, [](const Sample& s) { return s.g_cmd; }, "#1f77b4", false);
    ee.series(3, tr, [](const Sample& s) { return s.g_meas; }, "#ff7f0e", true);
    ee.marks(3, tr, true);
    files.push_back(dir + "/end_effector.svg");
    SVLA_TRY(ee.write(files.back()));

    Figure track("svla-run: tracking — largest joint error |q_cmd - q_meas| [mrad] and executed actions", 1, t0, t1);
    track.legend(kStateLegend);
    double hi = 0;
    auto err = [](const Sample& s) {
        double e = 0;
        for (int j = 0; j < 7; ++j) e = std::max(e, std::abs(s.q_cmd[j] - s.q_meas[j]));
        return e * 1e3;
    };
    for (const Sample& s : tr.samples) hi = std::max(hi, err(s));
    track.panel(0, "max joint error [mrad]", 0, hi, tr);
    track.series(0, tr, err, "#1f77b4", false);
    track.marks(0, tr, true);
    files.push_back(dir + "/tracking.svg");
    SVLA_TRY(track.write(files.back()));
    return files;
}

}  // namespace svla::firmware
