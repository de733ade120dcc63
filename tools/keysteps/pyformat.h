// svla-keysteps — text formats of the reference's outputs, so that consumers of StructVLA's CSV files
// read svla's files unchanged.
//
// The reference writes its CSVs with pandas (`DataFrame.to_csv(index=False)`): float columns print
// like Python's `repr(float)`, booleans as True/False, NaN as an empty field; JSON lists come from
// `json.dumps`; the real-robot `action` column is `str()` of a NumPy float64 array (numpy's
// FloatingFormat with precision 8 and 75-column line wrapping). Each function here reproduces one of
// those, byte for byte.
#pragma once

#include <string>
#include <string_view>

namespace svla::tools::keysteps {

// Python `repr(x)` of a double: shortest round-trip digits, positional for 1e-4 <= |x| < 1e16,
// otherwise scientific ("1e-05", "2.5e+16"); "nan", "inf", "-inf".
void append_py_repr(std::string& out, double x);

// A float cell as pandas writes it: repr, except NaN, which is an empty field.
void append_pandas_float(std::string& out, double x);

// `json.dumps(float)`: repr, but NaN, Infinity and -Infinity for the non-finite values.
void append_json_float(std::string& out, double x);

// `json.dumps(list_of_floats)`: "[a, b, c]".
void append_json_float_list(std::string& out, const double* v, int n);

// `str(numpy.array(v, dtype=float64))` for a 1-D array with NumPy's default print options
// (precision 8, floatmode 'maxprec', linewidth 75, no suppression). May contain newlines.
void append_numpy_array_str(std::string& out, const double* v, int n);

// A CSV cell the way Python's csv module (QUOTE_MINIMAL, delimiter ',', quotechar '"') writes it:
// quoted when it holds a comma, a quote, a CR or an LF; quotes doubled.
void append_csv_field(std::string& out, std::string_view field);

// A JSON string literal with the escapes of Python's json.dumps(..., ensure_ascii=False).
void append_json_string(std::string& out, std::string_view s);

}  // namespace svla::tools::keysteps
