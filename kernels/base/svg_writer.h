// svla ground floor — the one SVG writer: plain SVG 1.1 elements (rectangles, lines, polylines, text)
// appended to a string, numbers with two decimals, text escaped. No script, no external fonts.
// Used by svla-run's trace plots (firmware/plot.cpp) and svla-keysteps' episode plots
// (tools/keysteps/plot.cpp); each lays out its own figure and draws through this.
//
//   SvgWriter svg(960, 600);
//   svg.rect(0, 0, 960, 600, "white");
//   svg.text(60, 22, 14, "title");
//   svg.polyline_begin("#1f77b4", 1.5);
//   svg.point(x, y); ...
//   svg.polyline_end();
//   std::string file = svg.finish();
#pragma once

#include <cstdio>
#include <string>
#include <string_view>

namespace svla {

// Text for an SVG text node or attribute: <, >, & and " escaped, control characters as spaces.
inline std::string svg_escape(std::string_view s) {
    std::string o;
    o.reserve(s.size());
    for (char c : s) {
        switch (c) {
            case '<': o += "&lt;"; break;
            case '>': o += "&gt;"; break;
            case '&': o += "&amp;"; break;
            case '"': o += "&quot;"; break;
            default: o.push_back(static_cast<unsigned char>(c) < 0x20 ? ' ' : c);
        }
    }
    return o;
}

class SvgWriter {
public:
    // `root_attributes` go on the <svg> element as they are (e.g. font-family="sans-serif").
    SvgWriter(double width, double height, std::string_view root_attributes = {}) {
        out_ = "<svg xmlns=\"http://www.w3.org/2000/svg\"";
        number("width", width);
        number("height", height);
        out_ += " viewBox=\"0 0 " + format(width) + ' ' + format(height) + '"';
        open_end(root_attributes);
        out_ += '\n';
    }

    // `extra`: further attributes as they are (stroke-dasharray="2,2" opacity="0.7").
    void rect(double x, double y, double w, double h, std::string_view fill, std::string_view extra = {}) {
        out_ += "<rect";
        number("x", x);
        number("y", y);
        number("width", w);
        number("height", h);
        attribute("fill", fill);
        empty_end(extra);
    }
    // A line; `title` (escaped) becomes its tooltip.
    void line(double x1, double y1, double x2, double y2, std::string_view stroke, std::string_view extra = {},
              std::string_view title = {}) {
        out_ += "<line";
        number("x1", x1);
        number("x2", x2);
        number("y1", y1);
        number("y2", y2);
        attribute("stroke", stroke);
        if (title.empty()) return empty_end(extra);
        open_end(extra);
        out_ += "<title>" + svg_escape(title) + "</title></line>\n";
    }
    // Text at (x, y) of `size` px; `content` is escaped.
    void text(double x, double y, double size, std::string_view content, std::string_view extra = {}) {
        text_begin(x, y, size, extra);
        out_ += svg_escape(content);
        text_end();
    }
    // Text made of pieces (tspan()), for runs of different colours.
    void text_begin(double x, double y, double size, std::string_view extra = {}) {
        out_ += "<text";
        number("x", x);
        number("y", y);
        number("font-size", size);
        open_end(extra);
    }
    void tspan(std::string_view fill, std::string_view content) {
        out_ += "<tspan";
        attribute("fill", fill);
        out_ += '>' + svg_escape(content) + "</tspan>";
    }
    void text_end() { out_ += "</text>\n"; }

    // A polyline of the points given between begin and end; `dash` empty for a solid one.
    void polyline_begin(std::string_view stroke, double width, std::string_view dash = {}) {
        out_ += "<polyline";
        attribute("fill", "none");
        attribute("stroke", stroke);
        number("stroke-width", width);
        if (!dash.empty()) attribute("stroke-dasharray", dash);
        out_ += " points=\"";
    }
    void point(double x, double y) { out_ += format(x) + ',' + format(y) + ' '; }
    void polyline_end() { out_ += "\"/>\n"; }

    // The document, closed.
    std::string finish() {
        out_ += "</svg>\n";
        return std::move(out_);
    }

private:
    static std::string format(double v) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.2f", v);
        return buf;
    }
    void attribute(std::string_view name, std::string_view value) {
        ((((out_ += ' ') += name) += "=\"") += value) += '"';
    }
    void number(std::string_view name, double v) { attribute(name, format(v)); }
    void extra_attributes(std::string_view extra) {
        if (!extra.empty()) (out_ += ' ') += extra;
    }
    void open_end(std::string_view extra) {
        extra_attributes(extra);
        out_ += '>';
    }
    void empty_end(std::string_view extra) {
        extra_attributes(extra);
        out_ += "/>\n";
    }

    std::string out_;
};

}  // namespace svla
