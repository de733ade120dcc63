// The one SVG writer (kernels/base/svg_writer.h): elements as SVG 1.1 text, numbers with two
// decimals, text and tooltips escaped, the document closed once.
#include "kernels/base/svg_writer.h"

#include <gtest/gtest.h>

namespace svla {
namespace {

TEST(SvgWriter, EscapesMarkupAndControlCharacters) {
    EXPECT_EQ(svg_escape("a<b>&\"c\"\td"), "a&lt;b&gt;&amp;&quot;c&quot; d");
}

TEST(SvgWriter, WritesElementsInOrder) {
    SvgWriter svg(960, 600, "font-family=\"sans-serif\"");
    svg.rect(0, 0, 960, 600, "white");
    svg.line(1, 2, 3.456, 4, "#888", "stroke-dasharray=\"2,2\"");
    svg.line(5, 6, 7, 8, "red", {}, "0.5 s chunk: <late>");
    svg.text(10, 20, 12, "x < y");
    svg.polyline_begin("#1f77b4", 1.5, "4,3");
    svg.point(1, 2);
    svg.point(3, 4.126);
    svg.polyline_end();
    svg.text_begin(60, 580, 11);
    svg.tspan("#d62728", "flip (2)");
    svg.text_end();
    const std::string doc = svg.finish();
    EXPECT_EQ(doc,
              "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"960.00\" height=\"600.00\" viewBox=\"0 0 960.00 600.00\" "
              "font-family=\"sans-serif\">\n"
              "<rect x=\"0.00\" y=\"0.00\" width=\"960.00\" height=\"600.00\" fill=\"white\"/>\n"
              "<line x1=\"1.00\" x2=\"3.46\" y1=\"2.00\" y2=\"4.00\" stroke=\"#888\" stroke-dasharray=\"2,2\"/>\n"
              "<line x1=\"5.00\" x2=\"7.00\" y1=\"6.00\" y2=\"8.00\" stroke=\"red\"><title>0.5 s chunk: &lt;late&gt;</title></line>\n"
              "<text x=\"10.00\" y=\"20.00\" font-size=\"12.00\">x &lt; y</text>\n"
              "<polyline fill=\"none\" stroke=\"#1f77b4\" stroke-width=\"1.50\" stroke-dasharray=\"4,3\" points=\"1.00,2.00 3.00,4.13 \"/>\n"
              "<text x=\"60.00\" y=\"580.00\" font-size=\"11.00\"><tspan fill=\"#d62728\">flip (2)</tspan></text>\n"
              "</svg>\n");
}

}  // namespace
}  // namespace svla
