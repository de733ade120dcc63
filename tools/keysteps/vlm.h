// svla-keysteps — the optional VLM filter step of StructVLA (paper appendix, "VLM-based offline
// filtering"), without tying svla to one VLM service:
//  * vlm-request writes, per episode, a self-contained request: svla's filtering prompt (written from
//    the paper's rules, docs/keysteps.md §VLM), the instruction and the candidate rows with their
//    images (paths or base64 JPEG);
//  * vlm-apply reads the responses ({"filtered_ok", "problems", "kept_rows"}), validates each one and
//    writes the filtered CSV with the original schema. A response that is not a clean deletion-only
//    subset of its episode's candidates is refused: that episode keeps all its rows, and the report
//    says why. No row that was not a candidate can reach the output: rows are copied byte for byte.
#pragma once

#include <string>
#include <vector>

#include "tools/keysteps/episode.h"

namespace svla::tools::keysteps {

// The system prompt every request carries (svla's wording of the paper's six rules).
const std::string& vlm_system_prompt();

enum class ImageMode { kPath, kBase64 };

struct VlmRequestOptions {
    std::string csv;          // triplets_manifest.csv or keysteps.csv
    std::string episodes;     // the episodes file the CSV was extracted from (images, instruction)
    ReadOptions read;
    std::string out_dir;      // receives episode_<id>.json
    std::string image_root;   // relative image paths resolve against this (default: episodes' folder)
    ImageMode images = ImageMode::kPath;
    int max_side = 448;       // base64: downscale larger images (TurboJPEG) to this longer side
};

struct VlmRequestStats {
    int64_t episodes = 0, candidates = 0, images_embedded = 0, images_missing = 0;
};
Result<VlmRequestStats> write_vlm_requests(const VlmRequestOptions& options);

// Why a response was refused (each a distinct check).
enum class ResponseError {
    kNone,
    kUnreadable,        // file missing in the middle of reading, too large, I/O error
    kNotJson,           // syntax error
    kNotObject,         // top level is not an object
    kDuplicateKey,      // a top-level key twice
    kMissingField,      // filtered_ok, problems or kept_rows absent
    kUnknownField,      // any other key (the schema has additionalProperties: false)
    kFilteredOkType,    // filtered_ok not a boolean
    kProblemsType,      // problems not a list of strings
    kKeptRowsType,      // kept_rows not a list
    kNonIntegerRow,     // an entry of kept_rows is not an integer (float, string, bool, null, ...)
    kNegativeRow,
    kNotACandidate,     // a row that is not one of this episode's candidates
    kDuplicateRow,
    kOutOfOrder,        // not in the candidates' temporal order
    kEmptyKeptRows,     // deletes every candidate (allowed only with allow_empty)
    kFilteredOkFalse,   // the VLM reports the filtering failed
};
const char* response_error_name(ResponseError e);

struct ResponseCheck {
    ResponseError error = ResponseError::kNone;
    std::string message;                // for a person: what is wrong, where
    std::vector<int64_t> kept_rows;     // valid only when error == kNone
    std::vector<std::string> problems;  // as reported by the VLM (when readable)
};

// Validates one response text against the episode's candidate rows (in temporal order).
ResponseCheck check_vlm_response(const std::string& text, const std::vector<int64_t>& candidates, bool allow_empty);

struct VlmApplyOptions {
    std::string csv;           // the original keystep CSV
    std::string responses_dir; // episode_<id>.json per episode
    std::string out_csv;       // filtered CSV (original schema)
    std::string report;        // JSON report (default: out_csv + ".report.json")
    bool allow_empty = false;
};

struct VlmApplyStats {
    int64_t episodes = 0, applied = 0, refused = 0, no_response = 0;
    int64_t rows_in = 0, rows_out = 0;
};
Result<VlmApplyStats> apply_vlm_responses(const VlmApplyOptions& options);

// Standard base64 (RFC 4648) with padding.
std::string base64_encode(const std::string& bytes);

}  // namespace svla::tools::keysteps
