// svla-keysteps — per-episode SVG plot and keystep contact sheet (see plot.h).
#include "tools/keysteps/plot.h"

#include <turbojpeg.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>

#include "kernels/base/svg_writer.h"
#include "tools/keysteps/pyformat.h"
#include "tools/keysteps/textio.h"

namespace svla::tools::keysteps {

void keystep_colour(KeystepType type, unsigned char rgb[3]) {
    static const unsigned char kColours[kKeystepTypeCount][3] = {
        {214, 39, 40},    // flip: red
        {44, 160, 44},    // still: green
        {148, 103, 189},  // backfill: purple
        {255, 127, 14},   // gap_fill: orange
        {31, 119, 180},   // end: blue
    };
    const unsigned char* c = kColours[static_cast<int>(type)];
    rgb[0] = c[0];
    rgb[1] = c[1];
    rgb[2] = c[2];
}

namespace {

std::string colour_text(KeystepType type) {
    unsigned char c[3];
    keystep_colour(type, c);
    char buf[16];
    std::snprintf(buf, sizeof buf, "#%02x%02x%02x", c[0], c[1], c[2]);
    return buf;
}

// One panel: a y range, a box on the page, and helpers to map values into it.
struct Panel {
    double x0, y0, w, h;   // page box
    int steps;
    double ymax;
    double px(double t) const { return x0 + (steps > 1 ? t / (steps - 1) : 0.5) * w; }
    double py(double v) const {
        if (!std::isfinite(v)) v = ymax;
        v = std::clamp(v, 0.0, ymax);
        return y0 + h - v / ymax * h;
    }
};

std::string num(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.2f", v);
    return buf;
}

void polyline(SvgWriter& svg, const Panel& p, const std::vector<float>& v, const char* colour, double width,
              const char* dash = "") {
    svg.polyline_begin(colour, width, dash);
    for (size_t t = 0; t < v.size(); ++t) svg.point(p.px(static_cast<double>(t)), p.py(v[t]));
    svg.polyline_end();
}

// A threshold line, labelled right of the panel (or, with `left`, just inside its left edge).
void hline(SvgWriter& svg, const Panel& p, double v, const char* colour, const char* dash, const std::string& label,
           bool left = false) {
    if (!std::isfinite(v) || v > p.ymax) return;
    const double y = p.py(v);
    svg.line(p.x0, y, p.x0 + p.w, y, colour, std::string("stroke-dasharray=\"") + dash + "\"");
    svg.text(left ? p.x0 + 4 : p.x0 + p.w + 4, left ? y - 3 : y + 4, 10, label, std::string("fill=\"") + colour + "\"");
}

void frame(SvgWriter& svg, const Panel& p, const std::string& title) {
    svg.rect(p.x0, p.y0, p.w, p.h, "none", "stroke=\"#888\"");
    svg.text(p.x0, p.y0 - 5, 12, title);
    svg.text(p.x0 - 6, p.y0 + 10, 10, num(p.ymax), "text-anchor=\"end\"");
    svg.text(p.x0 - 6, p.y0 + p.h, 10, "0", "text-anchor=\"end\"");
}

double finite_max(const std::vector<float>& v, double floor) {
    double m = floor;
    for (float x : v)
        if (std::isfinite(x)) m = std::max(m, static_cast<double>(x));
    return m;
}

}  // namespace

Status write_episode_svg(const std::string& path, const std::string& title, const Extractor& ex, const EpisodeResult& r) {
    const Params& p = ex.params();
    const int T = static_cast<int>(ex.pos().size());
    const Thresholds& th = r.thresholds;
    const bool smoothed = p.logic != Logic::kLibero && p.flip_ema_win > 1;
    SvgWriter svg(960, 600, "font-family=\"sans-serif\"");
    svg.rect(0, 0, 960, 600, "white");
    svg.text(60, 22, 14, title);
    svg.text(60, 40, 11,
             "logic " + std::string(logic_name(p.logic)) + ", " + std::to_string(T) + " steps, gripper bits " +
                 binarize_mode_name(r.mode) + ", " + std::to_string(r.raw_change_points.size()) + " change points" +
                 (r.skipped ? ", SKIPPED" : ""),
             "fill=\"#555\"");

    Panel pos{60, 70, 760, 170, T, 0}, rot{60, 280, 760, 170, T, 0}, grip{60, 490, 760, 60, T, 1.0};
    pos.ymax = 1.1 * finite_max(ex.pos(), std::max({th.flip_enter_pos, th.still_pos > 100 ? 0.0 : th.still_pos, 1e-6}));
    rot.ymax = 1.1 * finite_max(ex.rot(), std::max({th.flip_enter_rot, th.still_rot > 100 ? 0.0 : th.still_rot, 1e-6}));
    frame(svg, pos, "translational speed |a[0:3]|  (grey raw" + std::string(smoothed ? ", blue EMA" : "") + ")");
    frame(svg, rot, "rotational speed |a[3:6]|  (grey raw" + std::string(smoothed ? ", blue EMA" : "") + ")");
    frame(svg, grip, "gripper command (grey, -1 .. 1) and bit (black, 0 / 1)");

    // Keystep markers across all panels.
    for (const Keystep& k : r.keysteps) {
        const std::string c = colour_text(k.type);
        const double x = pos.px(k.step_keystep);
        svg.line(x, pos.y0, x, grip.y0 + grip.h, c, "stroke-width=\"2\" opacity=\"0.6\"");
        svg.text(x + 2, pos.y0 + 12, 10, std::string(keystep_type_name(k.type)) + " " + std::to_string(k.step_keystep),
                 "fill=\"" + c + "\"");
    }
    for (int cp : r.change_points) {
        const double x = pos.px(cp);
        svg.line(x, grip.y0, x, grip.y0 + grip.h, "black", "stroke-dasharray=\"2,2\"");
    }
    polyline(svg, pos, ex.pos(), "#999", 1);
    polyline(svg, rot, ex.rot(), "#999", 1);
    if (smoothed) {
        polyline(svg, pos, ex.pos_smooth(), "#1f77b4", 1.5);
        polyline(svg, rot, ex.rot_smooth(), "#1f77b4", 1.5);
    }
    hline(svg, pos, th.flip_enter_pos, "#d62728", "6,3", "onset " + num(th.flip_enter_pos));
    hline(svg, rot, th.flip_enter_rot, "#d62728", "6,3", "onset " + num(th.flip_enter_rot));
    if (p.logic != Logic::kLibero) {
        hline(svg, pos, th.flip_enter_pos * p.flip_hysteresis, "#ff7f0e", "2,2", "hyst");
        hline(svg, rot, th.flip_enter_rot * p.flip_hysteresis, "#ff7f0e", "2,2", "hyst");
    }
    hline(svg, pos, th.still_pos, "#2ca02c", "6,3", "still " + num(th.still_pos), true);
    hline(svg, rot, th.still_rot, "#2ca02c", "6,3", "still " + num(th.still_rot), true);

    // Gripper: the command mapped from [-1, 1] onto the panel, and the bit.
    std::vector<float> command(ex.gripper().size());
    for (size_t t = 0; t < command.size(); ++t) command[t] = 0.5f * (ex.gripper()[t] + 1.0f);
    polyline(svg, grip, command, "#999", 1);
    const std::vector<uint8_t>& bits = ex.gripper_bits();
    std::vector<float> bitf(bits.begin(), bits.end());
    polyline(svg, grip, bitf, "black", 1.5);
    svg.text_begin(60, 580, 11);
    for (int t = 0; t < kKeystepTypeCount; ++t) {
        const KeystepType type = static_cast<KeystepType>(t);
        svg.tspan(colour_text(type), "\u25A0 " + std::string(keystep_type_name(type)) + " (" +
                                         std::to_string(r.counts[static_cast<size_t>(t)]) + ")  ");
    }
    svg.text_end();
    const std::string s = svg.finish();
    OutFile f;
    SVLA_TRY(f.open(path));
    SVLA_TRY(f.write(s));
    return f.close();
}

namespace {

struct TjHandle {
    tjhandle h = nullptr;
    ~TjHandle() {
        if (h) tjDestroy(h);
    }
};

// Decodes a JPEG scaled so that its longer side is at most `cell` (TurboJPEG's DCT scaling), RGB.
bool decode_scaled(tjhandle h, const std::string& jpeg, int cell, std::vector<unsigned char>& rgb, int& w, int& hgt) {
    int width = 0, height = 0, subsamp = 0, colorspace = 0;
    auto* buf = reinterpret_cast<const unsigned char*>(jpeg.data());
    if (tjDecompressHeader3(h, buf, static_cast<unsigned long>(jpeg.size()), &width, &height, &subsamp, &colorspace) != 0)
        return false;
    if (width <= 0 || height <= 0 || width > 16384 || height > 16384) return false;
    // The largest DCT scaling factor whose output fits the cell; the smallest one if none fits.
    int nf = 0;
    tjscalingfactor* sf = tjGetScalingFactors(&nf);
    long best_area = -1;
    w = width;
    hgt = height;
    int small_w = width, small_h = height;
    for (int i = 0; sf && i < nf; ++i) {
        const int sw = TJSCALED(width, sf[i]), sh = TJSCALED(height, sf[i]);
        const long area = static_cast<long>(sw) * sh;
        if (std::max(sw, sh) <= cell && area > best_area) {
            best_area = area;
            w = sw;
            hgt = sh;
        }
        if (area < static_cast<long>(small_w) * small_h) {
            small_w = sw;
            small_h = sh;
        }
    }
    if (best_area < 0) {
        w = small_w;
        hgt = small_h;
    }
    rgb.resize(static_cast<size_t>(w) * hgt * 3);
    return tjDecompress2(h, buf, static_cast<unsigned long>(jpeg.size()), rgb.data(), w, w * 3, hgt, TJPF_RGB, 0) == 0;
}

}  // namespace

Result<std::string> jpeg_fit(const std::string& jpeg, int max_side, int quality) {
    TjHandle dec;
    dec.h = tjInitDecompress();
    if (!dec.h) return Error(ErrorCode::kInternal, "TurboJPEG: cannot create a decompressor");
    int width = 0, height = 0, subsamp = 0, colorspace = 0;
    if (tjDecompressHeader3(dec.h, reinterpret_cast<const unsigned char*>(jpeg.data()), static_cast<unsigned long>(jpeg.size()),
                            &width, &height, &subsamp, &colorspace) != 0)
        return Error::make(ErrorCode::kCorrupt, "not a JPEG: %s", tjGetErrorStr2(dec.h));
    if (std::max(width, height) <= max_side) return jpeg;
    std::vector<unsigned char> rgb;
    int w = 0, h = 0;
    if (!decode_scaled(dec.h, jpeg, max_side, rgb, w, h))
        return Error::make(ErrorCode::kCorrupt, "JPEG does not decode: %s", tjGetErrorStr2(dec.h));
    TjHandle enc;
    enc.h = tjInitCompress();
    if (!enc.h) return Error(ErrorCode::kInternal, "TurboJPEG: cannot create a compressor");
    unsigned char* out = nullptr;
    unsigned long out_size = 0;
    if (tjCompress2(enc.h, rgb.data(), w, w * 3, h, TJPF_RGB, &out, &out_size, TJSAMP_420, quality, 0) != 0)
        return Error::make(ErrorCode::kInternal, "TurboJPEG: %s", tjGetErrorStr2(enc.h));
    std::string bytes(reinterpret_cast<const char*>(out), out_size);
    tjFree(out);
    return bytes;
}

Status write_contact_sheet(const std::string& path, const Episode& ep, const EpisodeResult& r, const std::string& image_root,
                           int cell) {
    const bool have_bytes = !ep.image_jpeg.empty();
    bool have_paths = false;
    for (const std::string& p : ep.image_paths) have_paths = have_paths || !p.empty();
    if ((!have_bytes && !have_paths) || r.keysteps.empty())
        return Error::make(ErrorCode::kNotFound, "episode %lld has no images", static_cast<long long>(ep.index));
    constexpr int kPad = 4, kBar = 8;
    const int n = static_cast<int>(r.keysteps.size());
    const int W = n * (cell + kPad) + kPad, H = cell + kBar + 2 * kPad;
    std::vector<unsigned char> canvas(static_cast<size_t>(W) * H * 3, 255);
    TjHandle dec;
    dec.h = tjInitDecompress();
    if (!dec.h) return Error(ErrorCode::kInternal, "TurboJPEG: cannot create a decompressor");
    std::vector<unsigned char> rgb;
    for (int i = 0; i < n; ++i) {
        const Keystep& k = r.keysteps[static_cast<size_t>(i)];
        const int ox = kPad + i * (cell + kPad), oy = kPad;
        std::string jpeg;
        size_t step = static_cast<size_t>(k.step_keystep);
        if (have_bytes && step < ep.image_jpeg.size()) {
            jpeg = ep.image_jpeg[step];
        } else if (step < ep.image_paths.size() && !ep.image_paths[step].empty()) {
            auto bytes = read_file(join_path(image_root, ep.image_paths[step]), 64u << 20);
            if (bytes.ok()) jpeg = std::move(bytes.value());
        }
        int w = 0, h = 0;
        const bool ok = !jpeg.empty() && decode_scaled(dec.h, jpeg, cell, rgb, w, h);
        for (int y = 0; y < cell; ++y)
            for (int x = 0; x < cell; ++x) {
                unsigned char* px = &canvas[(static_cast<size_t>(oy + y) * W + ox + x) * 3];
                if (ok && x < w && y < h) {
                    const unsigned char* src = &rgb[(static_cast<size_t>(y) * w + x) * 3];
                    px[0] = src[0];
                    px[1] = src[1];
                    px[2] = src[2];
                } else if (!ok) {
                    px[0] = px[1] = px[2] = 128;  // missing or undecodable frame
                }
            }
        unsigned char c[3];
        keystep_colour(k.type, c);
        for (int y = cell + kPad; y < cell + kPad + kBar; ++y)
            for (int x = 0; x < cell; ++x) {
                unsigned char* px = &canvas[(static_cast<size_t>(oy + y) * W + ox + x) * 3];
                px[0] = c[0];
                px[1] = c[1];
                px[2] = c[2];
            }
    }
    TjHandle enc;
    enc.h = tjInitCompress();
    if (!enc.h) return Error(ErrorCode::kInternal, "TurboJPEG: cannot create a compressor");
    unsigned char* out = nullptr;
    unsigned long out_size = 0;
    if (tjCompress2(enc.h, canvas.data(), W, W * 3, H, TJPF_RGB, &out, &out_size, TJSAMP_420, 90, 0) != 0)
        return Error::make(ErrorCode::kInternal, "TurboJPEG: %s", tjGetErrorStr2(enc.h));
    OutFile f;
    Status s = f.open(path);
    if (s.ok()) s = f.write(std::string_view(reinterpret_cast<const char*>(out), out_size));
    if (s.ok()) s = f.close();
    tjFree(out);
    return s;
}

}  // namespace svla::tools::keysteps
