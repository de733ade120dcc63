// svla-keysteps text formats against what Python 3.11 / NumPy 1.24 / pandas 1.5 print. The expected
// strings were printed by Debian 12's /usr/bin/python3 (repr(x), str(numpy.array(v, dtype=float64)),
// json.dumps, csv) and pasted here.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "tools/keysteps/pyformat.h"

namespace svla::tools::keysteps {
namespace {

std::string repr(double x) {
    std::string s;
    append_py_repr(s, x);
    return s;
}

std::string np_str(std::vector<double> v) {
    std::string s;
    append_numpy_array_str(s, v.data(), static_cast<int>(v.size()));
    return s;
}

TEST(PyRepr, MatchesPythonRepr) {
    EXPECT_EQ(repr(0.1), "0.1");
    EXPECT_EQ(repr(1e-05), "1e-05");
    EXPECT_EQ(repr(1e16), "1e+16");
    EXPECT_EQ(repr(123456789.0), "123456789.0");
    EXPECT_EQ(repr(-0.0), "-0.0");
    EXPECT_EQ(repr(0.30000000000000004), "0.30000000000000004");
    EXPECT_EQ(repr(1.5e-07), "1.5e-07");
    EXPECT_EQ(repr(9999999999999998.0), "9999999999999998.0");
    EXPECT_EQ(repr(0.0001), "0.0001");
    EXPECT_EQ(repr(100.0), "100.0");
    EXPECT_EQ(repr(1e22), "1e+22");
    EXPECT_EQ(repr(5e-324), "5e-324");
    EXPECT_EQ(repr(1.7976931348623157e308), "1.7976931348623157e+308");
    EXPECT_EQ(repr(std::numeric_limits<double>::quiet_NaN()), "nan");
    EXPECT_EQ(repr(-std::numeric_limits<double>::infinity()), "-inf");
    // A float32 value widened to double prints with all its digits, as pandas writes it.
    EXPECT_EQ(repr(static_cast<double>(0.1f)), "0.10000000149011612");
}

TEST(PandasFloat, NanIsAnEmptyCell) {
    std::string s;
    append_pandas_float(s, std::nan(""));
    EXPECT_EQ(s, "");
    append_pandas_float(s, std::numeric_limits<double>::infinity());
    EXPECT_EQ(s, "inf");
}

TEST(JsonList, MatchesJsonDumps) {
    std::vector<double> v = {0.5, -1e-05, 1.0, std::nan(""), std::numeric_limits<double>::infinity(),
                             -std::numeric_limits<double>::infinity()};
    std::string s;
    append_json_float_list(s, v.data(), static_cast<int>(v.size()));
    EXPECT_EQ(s, "[0.5, -1e-05, 1.0, NaN, Infinity, -Infinity]");
}

TEST(NumpyArrayStr, MatchesNumpy124) {
    const double nan = std::nan(""), inf = std::numeric_limits<double>::infinity();
    EXPECT_EQ(np_str({0.5, -0.25, 1.0, 0.0, 0.1, 0.2, 0.3}), "[ 0.5  -0.25  1.    0.    0.1   0.2   0.3 ]");
    EXPECT_EQ(np_str({3.6480773957237034e-10, 3.3219260675565465e-11, 1.9691270836119656e-10, -1.8636590937148867e-07,
                      -5.034904688727693e-07, 7.502791987690216e-08, 1.0}),
              "[ 3.64807740e-10  3.32192607e-11  1.96912708e-10 -1.86365909e-07\n"
              " -5.03490469e-07  7.50279199e-08  1.00000000e+00]");
    EXPECT_EQ(np_str({nan, -0.25, 1.0, inf, 0.1, -inf, 0.3}), "[  nan -0.25  1.     inf  0.1   -inf  0.3 ]");
    EXPECT_EQ(np_str({0, 0, 0, 0, 0, 0, 0}), "[0. 0. 0. 0. 0. 0. 0.]");
    EXPECT_EQ(np_str({1e8, 1, 2, 3, 4, 5, -1}), "[ 1.e+08  1.e+00  2.e+00  3.e+00  4.e+00  5.e+00 -1.e+00]");
    EXPECT_EQ(np_str({123.456789012, 0.001, -7.5, 1, 2, 3, 4}),
              "[ 1.23456789e+02  1.00000000e-03 -7.50000000e+00  1.00000000e+00\n"
              "  2.00000000e+00  3.00000000e+00  4.00000000e+00]");
    EXPECT_EQ(np_str({0.05496118605726852, 0.05173262625103425, -0.431859381958693, -0.2887943366350294,
                      0.8512739973094132, -0.9519434933517081, 1.0}),
              "[ 0.05496119  0.05173263 -0.43185938 -0.28879434  0.851274   -0.95194349\n  1.        ]");
    EXPECT_EQ(np_str({-1.0, -0.999999999, 1.0, 0.0, 0.0001, 0.2, 0.3}),
              "[-1.00000000e+00 -9.99999999e-01  1.00000000e+00  0.00000000e+00\n"
              "  1.00000000e-04  2.00000000e-01  3.00000000e-01]");
    EXPECT_EQ(np_str({1e-300, 1.0, 0, 0, 0, 0, 1}), "[1.e-300 1.e+000 0.e+000 0.e+000 0.e+000 0.e+000 1.e+000]");
    EXPECT_EQ(np_str({0.12345678951, 0.5, 0.25, -0.125, 0.1, 0.2, 0.3}),
              "[ 0.12345679  0.5         0.25       -0.125       0.1         0.2\n  0.3       ]");
}

TEST(CsvField, QuotesLikePythonCsv) {
    std::string s;
    append_csv_field(s, "plain");
    s += '|';
    append_csv_field(s, "a,b");
    s += '|';
    append_csv_field(s, "say \"hi\"");
    s += '|';
    append_csv_field(s, "two\nlines");
    s += '|';
    append_csv_field(s, "");
    EXPECT_EQ(s, "plain|\"a,b\"|\"say \"\"hi\"\"\"|\"two\nlines\"|");
}

TEST(JsonString, EscapesControlCharacters) {
    std::string s;
    append_json_string(s, "a\"b\\c\n\x01\xc3\xa9");
    EXPECT_EQ(s, "\"a\\\"b\\\\c\\n\\u0001\xc3\xa9\"");
}

}  // namespace
}  // namespace svla::tools::keysteps
