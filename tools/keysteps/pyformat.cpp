// svla-keysteps — Python / pandas / NumPy text formats (see pyformat.h).
#include "tools/keysteps/pyformat.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

namespace svla::tools::keysteps {

namespace {

// Shortest round-trip decimal digits of a finite double: "-"?, digits without a point, and the
// decimal exponent of the first digit (x = 0.d1d2d3... * 10^(exp+1)).
struct Decimal {
    bool negative = false;
    std::string digits;
    int exponent = 0;
};

Decimal shortest_decimal(double x) {
    char buf[64];
    auto res = std::to_chars(buf, buf + sizeof buf - 1, x, std::chars_format::scientific);
    *res.ptr = '\0';
    Decimal d;
    const char* p = buf;
    if (*p == '-') {
        d.negative = true;
        ++p;
    }
    for (; p < res.ptr && *p != 'e'; ++p) {
        if (*p != '.') d.digits.push_back(*p);
    }
    if (p < res.ptr && *p == 'e') d.exponent = std::atoi(p + 1);
    return d;
}

void append_exponent(std::string& out, int exponent, int min_digits) {
    out.push_back(exponent < 0 ? '-' : '+');
    std::string e = std::to_string(exponent < 0 ? -exponent : exponent);
    if (static_cast<int>(e.size()) < min_digits) out.append(static_cast<size_t>(min_digits) - e.size(), '0');
    out += e;
}

// The integer and fraction digits of NumPy's dragon4_positional(x, precision, unique=True,
// fractional=True, trim='.'): the shortest round-trip digits, or, when those need more than
// `precision` fraction digits, the exact value rounded to `precision` digits with trailing zeros
// removed.
void positional_parts(double x, int precision, std::string& int_part, std::string& frac_part) {
    char buf[400];
    auto res = std::to_chars(buf, buf + sizeof buf - 1, x, std::chars_format::fixed);
    std::string s(buf, res.ptr);
    size_t dot = s.find('.');
    if (dot != std::string::npos && static_cast<int>(s.size() - dot - 1) > precision) {
        int n = std::snprintf(buf, sizeof buf, "%.*f", precision, x);
        s.assign(buf, static_cast<size_t>(n));
        dot = s.find('.');
        while (!s.empty() && s.back() == '0' && dot != std::string::npos && s.size() > dot + 1) s.pop_back();
    }
    if (dot == std::string::npos) {
        int_part = s;
        frac_part.clear();
    } else {
        int_part = s.substr(0, dot);
        frac_part = s.substr(dot + 1);
    }
}

// The same for dragon4_scientific(x, precision, unique=True, trim='.'): mantissa integer digit
// (with sign), mantissa fraction digits and the decimal exponent.
void scientific_parts(double x, int precision, std::string& int_part, std::string& frac_part, int& exponent) {
    Decimal d = shortest_decimal(x);
    if (static_cast<int>(d.digits.size()) - 1 > precision) {
        char buf[64];
        std::snprintf(buf, sizeof buf, "%.*e", precision, x);
        d = Decimal{};
        const char* p = buf;
        if (*p == '-') {
            d.negative = true;
            ++p;
        }
        for (; *p && *p != 'e'; ++p)
            if (*p != '.') d.digits.push_back(*p);
        if (*p == 'e') d.exponent = std::atoi(p + 1);
        while (d.digits.size() > 1 && d.digits.back() == '0') d.digits.pop_back();
    }
    int_part = (d.negative ? "-" : "") + d.digits.substr(0, 1);
    frac_part = d.digits.substr(1);
    exponent = d.exponent;
}

}  // namespace

void append_py_repr(std::string& out, double x) {
    if (std::isnan(x)) {
        out += "nan";
        return;
    }
    if (std::isinf(x)) {
        out += x < 0 ? "-inf" : "inf";
        return;
    }
    Decimal d = shortest_decimal(x);
    if (d.negative) out.push_back('-');
    const int e = d.exponent;
    const int n = static_cast<int>(d.digits.size());
    if (e >= -4 && e < 16) {
        if (e >= 0) {
            // Integer part: the first e+1 digits, padded with zeros.
            for (int i = 0; i <= e; ++i) out.push_back(i < n ? d.digits[static_cast<size_t>(i)] : '0');
            out.push_back('.');
            if (n > e + 1)
                out.append(d.digits, static_cast<size_t>(e + 1), std::string::npos);
            else
                out.push_back('0');
        } else {
            out += "0.";
            out.append(static_cast<size_t>(-e - 1), '0');
            out += d.digits;
        }
    } else {
        out.push_back(d.digits[0]);
        if (n > 1) {
            out.push_back('.');
            out.append(d.digits, 1, std::string::npos);
        }
        out.push_back('e');
        append_exponent(out, e, 2);
    }
}

void append_pandas_float(std::string& out, double x) {
    if (std::isnan(x)) return;
    append_py_repr(out, x);
}

void append_json_float(std::string& out, double x) {
    if (std::isnan(x)) {
        out += "NaN";
    } else if (std::isinf(x)) {
        out += x < 0 ? "-Infinity" : "Infinity";
    } else {
        append_py_repr(out, x);
    }
}

void append_json_float_list(std::string& out, const double* v, int n) {
    out.push_back('[');
    for (int i = 0; i < n; ++i) {
        if (i) out += ", ";
        append_json_float(out, v[i]);
    }
    out.push_back(']');
}

void append_numpy_array_str(std::string& out, const double* v, int n) {
    constexpr int kPrecision = 8;    // numpy print option `precision`
    constexpr int kLineWidth = 75;   // numpy print option `linewidth`
    if (n <= 0) {
        out += "[]";
        return;
    }
    // FloatingFormat.fillFormat: exponential mode from the non-zero finite values.
    bool any_finite = false, exp_format = false, any_nonfinite = false, neg_inf = false;
    double max_abs = 0, min_abs = 0;
    bool have_nonzero = false;
    for (int i = 0; i < n; ++i) {
        if (!std::isfinite(v[i])) {
            any_nonfinite = true;
            if (std::isinf(v[i]) && v[i] < 0) neg_inf = true;
            continue;
        }
        any_finite = true;
        if (v[i] == 0) continue;
        double a = std::fabs(v[i]);
        if (!have_nonzero) {
            max_abs = min_abs = a;
            have_nonzero = true;
        } else {
            max_abs = std::max(max_abs, a);
            min_abs = std::min(min_abs, a);
        }
    }
    if (have_nonzero && (max_abs >= 1e8 || min_abs < 0.0001 || max_abs / min_abs > 1000.0)) exp_format = true;

    std::vector<std::string> ints(static_cast<size_t>(n)), fracs(static_cast<size_t>(n));
    std::vector<int> exps(static_cast<size_t>(n), 0);
    int pad_left = 0, pad_right = 0, precision = 0, exp_size = -1;
    if (any_finite) {
        for (int i = 0; i < n; ++i) {
            if (!std::isfinite(v[i])) continue;
            size_t k = static_cast<size_t>(i);
            if (exp_format) {
                scientific_parts(v[i], kPrecision, ints[k], fracs[k], exps[k]);
                std::string e;
                append_exponent(e, exps[k], 2);
                exp_size = std::max(exp_size, static_cast<int>(e.size()) - 1);
            } else {
                positional_parts(v[i], kPrecision, ints[k], fracs[k]);
            }
            pad_left = std::max(pad_left, static_cast<int>(ints[k].size()));
            precision = std::max(precision, static_cast<int>(fracs[k].size()));
        }
        pad_right = exp_format ? exp_size + 2 + precision : precision;
    }
    if (any_nonfinite) {
        const int offset = pad_right + 1;
        pad_left = std::max({pad_left, 3 - offset, 3 + (neg_inf ? 1 : 0) - offset});
    }

    auto element = [&](int i) {
        std::string s;
        size_t k = static_cast<size_t>(i);
        if (!std::isfinite(v[i])) {
            const char* word = std::isnan(v[i]) ? "nan" : (v[i] < 0 ? "-inf" : "inf");
            int width = pad_left + pad_right + 1 - static_cast<int>(std::strlen(word));
            s.append(static_cast<size_t>(std::max(0, width)), ' ');
            s += word;
            return s;
        }
        s.append(static_cast<size_t>(std::max(0, pad_left - static_cast<int>(ints[k].size()))), ' ');
        s += ints[k];
        s.push_back('.');
        s += fracs[k];
        if (exp_format) {
            s.append(static_cast<size_t>(precision) - fracs[k].size(), '0');
            s.push_back('e');
            append_exponent(s, exps[k], exp_size);
        } else {
            s.append(static_cast<size_t>(pad_right) - fracs[k].size(), ' ');
        }
        return s;
    };

    // _formatArray for one axis: words separated by ' ', wrapped before a word that would pass
    // linewidth - 1 (one column is kept for ']'); continuation lines start with one space.
    const size_t elem_width = kLineWidth - 1;
    std::string s, line = " ";
    for (int i = 0; i < n; ++i) {
        std::string word = element(i);
        bool wrap = line.size() + word.size() > elem_width && line.size() > 1;
        if (wrap) {
            while (!line.empty() && line.back() == ' ') line.pop_back();
            s += line;
            s.push_back('\n');
            line = " ";
        }
        line += word;
        if (i + 1 < n) line.push_back(' ');
    }
    s += line;
    out.push_back('[');
    out.append(s, 1, std::string::npos);
    out.push_back(']');
}

void append_csv_field(std::string& out, std::string_view field) {
    bool quote = field.find_first_of(",\"\n\r") != std::string_view::npos;
    if (!quote) {
        out.append(field);
        return;
    }
    out.push_back('"');
    for (char c : field) {
        if (c == '"') out.push_back('"');
        out.push_back(c);
    }
    out.push_back('"');
}

void append_json_string(std::string& out, std::string_view s) {
    out.push_back('"');
    for (unsigned char c : s) {
        switch (c) {
            case '"': out += "\\\""; break;
            case '\\': out += "\\\\"; break;
            case '\n': out += "\\n"; break;
            case '\r': out += "\\r"; break;
            case '\t': out += "\\t"; break;
            case '\b': out += "\\b"; break;
            case '\f': out += "\\f"; break;
            default:
                if (c < 0x20) {
                    char buf[8];
                    std::snprintf(buf, sizeof buf, "\\u%04x", c);
                    out += buf;
                } else {
                    out.push_back(static_cast<char>(c));
                }
        }
    }
    out.push_back('"');
}

}  // namespace svla::tools::keysteps
