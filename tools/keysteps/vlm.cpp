// svla-keysteps — VLM request / apply (see vlm.h).
#include "tools/keysteps/vlm.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <charconv>
#include <set>
#include <unordered_set>

#include "tools/keysteps/csv.h"
#include "tools/keysteps/pipeline.h"
#include "tools/keysteps/plot.h"
#include "tools/keysteps/textio.h"

namespace svla::tools::keysteps {

namespace {

using ojson = nlohmann::ordered_json;

// svla's own wording of the six filtering rules of StructVLA's paper (appendix, VLM-based offline
// filtering); see docs/keysteps.md.
const std::string kSystemPrompt =
    "You review candidate key frames of one robot manipulation episode. The candidates were picked "
    "automatically from the robot's motion: moments right after the gripper opened or closed, and moments "
    "where the arm came to rest. You get the task instruction, then the candidates in time order, each with "
    "its row number and its camera image. Decide which candidates to delete, following these rules.\n"
    "1. You may only delete. Do not add frames, reorder them, rewrite the instruction or describe a new "
    "sequence.\n"
    "2. Delete a candidate only when its image gives clear evidence of one of these: it is an unstable moment "
    "caused by noise in the controller, jitter of the hardware or a short-lived wobble; it is a spurious detection that does not "
    "fit a sensible progression of the task; it is almost the same picture as a neighbouring candidate that "
    "you keep and adds next to no information.\n"
    "3. If you are not sure, keep the candidate. Keep enough candidates that the main course of the task stays "
    "visible from start to end; never cut an ordinary episode down to a single frame.\n"
    "4. If several neighbouring candidates show practically the same resting pose, keep the earliest of them "
    "and delete the later ones.\n"
    "5. List the rows you keep in their original time order.\n"
    "6. Judge only what is visible: whether the frames fit the task and agree with their neighbours in time. "
    "Apply no other criteria.\n"
    "The images are the evidence; the instruction is background only.\n"
    "Reply with exactly one JSON object and nothing else: {\"filtered_ok\": <true if you could judge the "
    "episode>, \"problems\": [<short notes, may be empty>], \"kept_rows\": [<the row numbers you keep>]}.";

ojson response_schema() {
    return ojson::parse(R"({"type": "object",
        "properties": {"filtered_ok": {"type": "boolean"},
                       "problems": {"type": "array", "items": {"type": "string"}},
                       "kept_rows": {"type": "array", "items": {"type": "integer"}}},
        "required": ["filtered_ok", "problems", "kept_rows"],
        "additionalProperties": false})");
}

struct CsvRow {
    int64_t row = 0;       // 0-based data row index in the CSV (the reference's csv_row_id)
    int64_t step = 0;
    int64_t idx = 0;
    std::string type;
    std::string raw;       // the record's exact bytes
};

// Reads a keystep CSV as contiguous groups of rows per episode_id.
class CsvGroups {
public:
    explicit CsvGroups(const ByteSource& src) : reader_(src), src_(src) {}

    Status open() {
        SVLA_ASSIGN_OR_RETURN(bool ok, reader_.next(header_, &header_raw_));
        if (!ok) return Error::make(ErrorCode::kCorrupt, "%s: empty CSV", src_.name().c_str());
        col_ep_ = csv_column(header_, {"episode_id"});
        col_step_ = csv_column(header_, {"step_keystep"});
        col_idx_ = csv_column(header_, {"idx_keystep"});
        col_type_ = csv_column(header_, {"keystep_type", "type"});
        if (col_ep_ < 0 || col_step_ < 0)
            return Error::make(ErrorCode::kCorrupt, "%s: needs episode_id and step_keystep columns", src_.name().c_str());
        return advance();
    }
    const std::string& header_raw() const { return header_raw_; }
    bool done() const { return !have_pending_; }

    // The next episode's rows (in file order); the id is the episode_id text.
    Status next(std::string& id, std::vector<CsvRow>& rows) {
        rows.clear();
        id = pending_id_;
        while (have_pending_ && pending_id_ == id) {
            rows.push_back(std::move(pending_));
            SVLA_TRY(advance());
        }
        finished_.insert(id);
        return Status();
    }

private:
    Status advance() {
        have_pending_ = false;
        for (;;) {
            SVLA_ASSIGN_OR_RETURN(bool more, reader_.next(fields_, &pending_.raw));
            if (!more) return Status();
            if (fields_.size() == 1 && fields_[0].empty()) continue;
            if (fields_.size() != header_.size())
                return Error::make(ErrorCode::kCorrupt, "%s: line %llu has %zu fields, the header %zu", src_.name().c_str(),
                                   reader_.line(), fields_.size(), header_.size());
            break;
        }
        auto int_field = [&](int col, int64_t& out) -> Status {
            if (col < 0) return Status();
            const std::string& s = fields_[static_cast<size_t>(col)];
            auto r = std::from_chars(s.data(), s.data() + s.size(), out);
            if (r.ec != std::errc() || r.ptr != s.data() + s.size())
                return Error::make(ErrorCode::kCorrupt, "%s: line %llu: '%s' is not an integer", src_.name().c_str(),
                                   reader_.line(), s.c_str());
            return Status();
        };
        pending_.row = next_row_++;
        SVLA_TRY(int_field(col_step_, pending_.step));
        pending_.idx = 0;
        SVLA_TRY(int_field(col_idx_, pending_.idx));
        pending_.type = col_type_ >= 0 ? fields_[static_cast<size_t>(col_type_)] : "";
        const std::string& id = fields_[static_cast<size_t>(col_ep_)];
        if (id != pending_id_ && finished_.count(id))
            return Error::make(ErrorCode::kCorrupt, "%s: line %llu: rows of episode '%s' are not contiguous", src_.name().c_str(),
                               reader_.line(), id.c_str());
        pending_id_ = id;
        have_pending_ = true;
        return Status();
    }

    CsvReader reader_;
    const ByteSource& src_;
    std::vector<std::string> header_, fields_;
    std::string header_raw_;
    int col_ep_ = -1, col_step_ = -1, col_idx_ = -1, col_type_ = -1;
    CsvRow pending_;
    std::string pending_id_;
    bool have_pending_ = false;
    int64_t next_row_ = 0;
    std::unordered_set<std::string> finished_;
};

// Candidates in temporal order: by step, then global index (VLM_filter.py), file order for ties.
void temporal_order(std::vector<CsvRow>& rows) {
    std::stable_sort(rows.begin(), rows.end(), [](const CsvRow& a, const CsvRow& b) {
        return a.step != b.step ? a.step < b.step : a.idx < b.idx;
    });
}

}  // namespace

const std::string& vlm_system_prompt() { return kSystemPrompt; }

std::string base64_encode(const std::string& in) {
    static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    out.reserve((in.size() + 2) / 3 * 4);
    size_t i = 0;
    for (; i + 2 < in.size(); i += 3) {
        uint32_t v = static_cast<uint32_t>(static_cast<unsigned char>(in[i])) << 16 |
                     static_cast<uint32_t>(static_cast<unsigned char>(in[i + 1])) << 8 | static_cast<unsigned char>(in[i + 2]);
        out.push_back(kAlphabet[v >> 18]);
        out.push_back(kAlphabet[(v >> 12) & 63]);
        out.push_back(kAlphabet[(v >> 6) & 63]);
        out.push_back(kAlphabet[v & 63]);
    }
    if (i < in.size()) {
        uint32_t v = static_cast<uint32_t>(static_cast<unsigned char>(in[i])) << 16;
        if (i + 1 < in.size()) v |= static_cast<uint32_t>(static_cast<unsigned char>(in[i + 1])) << 8;
        out.push_back(kAlphabet[v >> 18]);
        out.push_back(kAlphabet[(v >> 12) & 63]);
        out.push_back(i + 1 < in.size() ? kAlphabet[(v >> 6) & 63] : '=');
        out.push_back('=');
    }
    return out;
}

Result<VlmRequestStats> write_vlm_requests(const VlmRequestOptions& o) {
    SVLA_ASSIGN_OR_RETURN(std::unique_ptr<ByteSource> csv_src, open_file_source(o.csv));
    CsvGroups groups(*csv_src);
    SVLA_TRY(groups.open());
    SVLA_TRY(make_dirs(o.out_dir));
    const std::string image_root = o.image_root.empty() ? parent_dir(o.episodes) : o.image_root;
    VlmRequestStats st;
    std::string id;
    std::vector<CsvRow> rows;
    bool have_group = false;
    int64_t group_ep = -1;
    auto load_group = [&]() -> Status {
        have_group = false;
        if (groups.done()) return Status();
        SVLA_TRY(groups.next(id, rows));
        int64_t v = -1;
        auto r = std::from_chars(id.data(), id.data() + id.size(), v);
        if (r.ec != std::errc() || r.ptr != id.data() + id.size() || v < 0)
            return Error::make(ErrorCode::kCorrupt, "%s: episode_id '%s' is not an episode index", o.csv.c_str(), id.c_str());
        if (v <= group_ep)
            return Error::make(ErrorCode::kCorrupt, "%s: episode %lld comes after episode %lld; rows must follow the input order",
                               o.csv.c_str(), static_cast<long long>(v), static_cast<long long>(group_ep));
        group_ep = v;
        have_group = true;
        return Status();
    };
    SVLA_TRY(load_group());
    ReadOptions ro = o.read;
    ro.load_image_bytes = true;
    Status read = read_episodes(o.episodes, ro, [&](Episode& ep) -> Status {
        if (!have_group || group_ep != ep.index) return Status();
        temporal_order(rows);
        ojson req;
        req["format"] = "svla-keysteps/vlm-request-1";
        req["episode_id"] = id;
        req["instruction"] = instruction_of(ep);
        req["source_csv"] = o.csv;
        req["system_prompt"] = kSystemPrompt;
        std::string intro = "Task instruction: " + instruction_of(ep) +
                            "\nThe candidates follow in time order. Each line gives the row number, the step within the "
                            "episode and the cue that picked it; its image follows the line. Return the row numbers to keep.";
        ojson content = ojson::array();
        content.push_back({{"type", "text"}, {"text", intro}});
        ojson cands = ojson::array();
        for (size_t i = 0; i < rows.size(); ++i) {
            const CsvRow& r = rows[i];
            if (r.step < 0 || r.step >= ep.steps)
                return Error::make(ErrorCode::kCorrupt, "%s: row %lld: step %lld is outside episode %lld (%d steps)", o.csv.c_str(),
                                   static_cast<long long>(r.row), static_cast<long long>(r.step),
                                   static_cast<long long>(ep.index), ep.steps);
            ojson c;
            c["row"] = r.row;
            c["step_keystep"] = r.step;
            c["keystep_type"] = r.type;
            char line[160];
            std::snprintf(line, sizeof line, "%02zu. row=%lld, step=%lld, cue=%s", i, static_cast<long long>(r.row),
                          static_cast<long long>(r.step), r.type.c_str());
            content.push_back({{"type", "text"}, {"text", line}});
            const size_t s = static_cast<size_t>(r.step);
            std::string path = s < ep.image_paths.size() ? ep.image_paths[s] : "";
            if (!path.empty()) c["image_path"] = join_path(image_root, path);
            ojson image = {{"type", "image"}, {"row", r.row}};
            if (!path.empty()) image["path"] = join_path(image_root, path);
            if (o.images == ImageMode::kBase64) {
                std::string bytes;
                if (s < ep.image_jpeg.size()) {
                    bytes = ep.image_jpeg[s];
                } else if (!path.empty()) {
                    auto f = read_file(join_path(image_root, path), 64u << 20);
                    if (!f.ok()) return f.error();
                    bytes = std::move(f.value());
                }
                if (!bytes.empty()) {
                    auto fitted = jpeg_fit(bytes, o.max_side);
                    if (!fitted.ok())
                        return fitted.error().with_context("%s: episode %lld step %lld image", o.episodes.c_str(),
                                                           static_cast<long long>(ep.index), static_cast<long long>(r.step));
                    image["media_type"] = "image/jpeg";
                    image["base64"] = base64_encode(fitted.value());
                    ++st.images_embedded;
                }
            }
            if (!image.contains("path") && !image.contains("base64")) ++st.images_missing;
            content.push_back(image);
            cands.push_back(c);
        }
        req["user_content"] = content;
        req["candidates"] = cands;
        req["response_schema"] = response_schema();
        OutFile f;
        SVLA_TRY(f.open(join_path(o.out_dir, "episode_" + id + ".json")));
        SVLA_TRY(f.write(req.dump(2, ' ', false, ojson::error_handler_t::replace)));
        SVLA_TRY(f.write("\n"));
        SVLA_TRY(f.close());
        ++st.episodes;
        st.candidates += static_cast<int64_t>(rows.size());
        return load_group();
    });
    SVLA_TRY(read);
    if (have_group)
        return Error::make(ErrorCode::kCorrupt, "%s: episode %s is not in %s (or the rows are out of input order)", o.csv.c_str(),
                           id.c_str(), o.episodes.c_str());
    return st;
}

const char* response_error_name(ResponseError e) {
    switch (e) {
        case ResponseError::kNone: return "ok";
        case ResponseError::kUnreadable: return "unreadable";
        case ResponseError::kNotJson: return "not_json";
        case ResponseError::kNotObject: return "not_object";
        case ResponseError::kDuplicateKey: return "duplicate_key";
        case ResponseError::kMissingField: return "missing_field";
        case ResponseError::kUnknownField: return "unknown_field";
        case ResponseError::kFilteredOkType: return "filtered_ok_not_boolean";
        case ResponseError::kProblemsType: return "problems_not_string_list";
        case ResponseError::kKeptRowsType: return "kept_rows_not_list";
        case ResponseError::kNonIntegerRow: return "row_not_integer";
        case ResponseError::kNegativeRow: return "row_negative";
        case ResponseError::kNotACandidate: return "row_not_a_candidate";
        case ResponseError::kDuplicateRow: return "row_repeated";
        case ResponseError::kOutOfOrder: return "rows_out_of_order";
        case ResponseError::kEmptyKeptRows: return "deletes_every_candidate";
        case ResponseError::kFilteredOkFalse: return "filtered_ok_false";
    }
    return "?";
}

ResponseCheck check_vlm_response(const std::string& text, const std::vector<int64_t>& candidates, bool allow_empty) {
    ResponseCheck c;
    auto refuse = [&](ResponseError e, std::string msg) {
        c.error = e;
        c.message = std::move(msg);
        c.kept_rows.clear();
        return c;
    };
    std::string duplicate;
    std::set<std::string> top_keys;
    auto cb = [&](int depth, nlohmann::json::parse_event_t event, nlohmann::json& parsed) {
        if (event == nlohmann::json::parse_event_t::key && depth == 1 && parsed.is_string()) {
            const std::string& k = parsed.get_ref<const std::string&>();
            if (!top_keys.insert(k).second && duplicate.empty()) duplicate = k;
        }
        return true;
    };
    nlohmann::json doc;
    try {
        doc = nlohmann::json::parse(text, cb, false);
    } catch (const std::exception& e) {
        return refuse(ResponseError::kNotJson, std::string("not valid JSON: ") + e.what());
    }
    if (doc.is_discarded()) return refuse(ResponseError::kNotJson, "not valid JSON");
    if (!doc.is_object()) return refuse(ResponseError::kNotObject, std::string("the response is a JSON ") + doc.type_name() + ", not an object");
    if (!duplicate.empty()) return refuse(ResponseError::kDuplicateKey, "key '" + duplicate + "' appears more than once");
    for (const char* k : {"filtered_ok", "problems", "kept_rows"})
        if (!doc.contains(k)) return refuse(ResponseError::kMissingField, std::string("'") + k + "' is missing");
    for (auto it = doc.begin(); it != doc.end(); ++it)
        if (it.key() != "filtered_ok" && it.key() != "problems" && it.key() != "kept_rows")
            return refuse(ResponseError::kUnknownField, "unexpected key '" + it.key() + "' (only filtered_ok, problems, kept_rows)");
    const auto& ok = doc["filtered_ok"];
    if (!ok.is_boolean()) return refuse(ResponseError::kFilteredOkType, std::string("'filtered_ok' is a ") + ok.type_name() + ", not a boolean");
    const auto& problems = doc["problems"];
    if (!problems.is_array()) return refuse(ResponseError::kProblemsType, std::string("'problems' is a ") + problems.type_name() + ", not a list");
    for (size_t i = 0; i < problems.size(); ++i) {
        if (!problems[i].is_string())
            return refuse(ResponseError::kProblemsType, "problems[" + std::to_string(i) + "] is a " + problems[i].type_name() + ", not a string");
        c.problems.push_back(problems[i].get<std::string>());
    }
    const auto& kept = doc["kept_rows"];
    if (!kept.is_array()) return refuse(ResponseError::kKeptRowsType, std::string("'kept_rows' is a ") + kept.type_name() + ", not a list");
    std::vector<int64_t> rows;
    for (size_t i = 0; i < kept.size(); ++i) {
        const auto& v = kept[i];
        if (v.is_number_unsigned()) {
            if (v.get<uint64_t>() > static_cast<uint64_t>(INT64_MAX))
                return refuse(ResponseError::kNotACandidate, "kept_rows[" + std::to_string(i) + "] is far beyond every row");
            rows.push_back(static_cast<int64_t>(v.get<uint64_t>()));
        } else if (v.is_number_integer()) {
            int64_t r = v.get<int64_t>();
            if (r < 0) return refuse(ResponseError::kNegativeRow, "kept_rows[" + std::to_string(i) + "] = " + std::to_string(r) + " is negative");
            rows.push_back(r);
        } else {
            std::string what = v.is_number_float() ? "the number " + v.dump() : std::string("a ") + v.type_name();
            return refuse(ResponseError::kNonIntegerRow, "kept_rows[" + std::to_string(i) + "] is " + what + ", not an integer row");
        }
    }
    if (!ok.get<bool>()) return refuse(ResponseError::kFilteredOkFalse, "filtered_ok is false: the VLM reports it could not filter");
    // Subset, in order, no repeats: walk the candidates once.
    size_t pos = 0;
    for (size_t i = 0; i < rows.size(); ++i) {
        auto at = std::find(candidates.begin(), candidates.end(), rows[i]);
        if (at == candidates.end())
            return refuse(ResponseError::kNotACandidate, "kept_rows[" + std::to_string(i) + "] = " + std::to_string(rows[i]) +
                                                             " is not a candidate of this episode");
        const size_t where = static_cast<size_t>(at - candidates.begin());
        if (std::find(rows.begin(), rows.begin() + static_cast<long>(i), rows[i]) != rows.begin() + static_cast<long>(i))
            return refuse(ResponseError::kDuplicateRow, "row " + std::to_string(rows[i]) + " is listed twice");
        if (i > 0 && where < pos)
            return refuse(ResponseError::kOutOfOrder, "row " + std::to_string(rows[i]) + " comes before row " +
                                                          std::to_string(rows[i - 1]) + " in time; keep the original order");
        pos = where;
    }
    if (rows.empty() && !candidates.empty() && !allow_empty)
        return refuse(ResponseError::kEmptyKeptRows, "kept_rows is empty: it would delete all " + std::to_string(candidates.size()) + " candidates");
    c.kept_rows = std::move(rows);
    return c;
}

Result<VlmApplyStats> apply_vlm_responses(const VlmApplyOptions& o) {
    SVLA_ASSIGN_OR_RETURN(std::unique_ptr<ByteSource> csv_src, open_file_source(o.csv));
    CsvGroups groups(*csv_src);
    SVLA_TRY(groups.open());
    OutFile out;
    SVLA_TRY(out.open(o.out_csv));
    SVLA_TRY(out.write(groups.header_raw()));
    ojson report_eps = ojson::array();
    VlmApplyStats st;
    std::string id;
    std::vector<CsvRow> rows;
    while (!groups.done()) {
        SVLA_TRY(groups.next(id, rows));
        ++st.episodes;
        st.rows_in += static_cast<int64_t>(rows.size());
        std::vector<CsvRow> ordered = rows;
        temporal_order(ordered);
        std::vector<int64_t> candidates;
        for (const CsvRow& r : ordered) candidates.push_back(r.row);
        ojson entry = {{"episode_id", id}, {"candidates", rows.size()}};
        const std::string path = join_path(o.responses_dir, "episode_" + id + ".json");
        std::vector<int64_t> keep;
        if (!file_exists(path)) {
            ++st.no_response;
            entry["status"] = "no_response";
            keep = candidates;
        } else {
            auto text = read_file(path, 1u << 20);
            ResponseCheck check;
            if (!text.ok()) {
                check.error = ResponseError::kUnreadable;
                check.message = text.message();
            } else {
                check = check_vlm_response(text.value(), candidates, o.allow_empty);
            }
            if (check.error == ResponseError::kNone) {
                ++st.applied;
                entry["status"] = "applied";
                keep = check.kept_rows;
            } else {
                ++st.refused;
                entry["status"] = "refused";
                entry["error"] = response_error_name(check.error);
                entry["message"] = check.message;
                keep = candidates;
            }
            entry["response"] = path;
            if (!check.problems.empty()) entry["problems"] = check.problems;
        }
        // Copy the kept rows in their original file order, byte for byte.
        std::set<int64_t> keep_set(keep.begin(), keep.end());
        int64_t kept = 0;
        for (const CsvRow& r : rows) {
            if (!keep_set.count(r.row)) continue;
            SVLA_TRY(out.write(r.raw));
            ++kept;
        }
        entry["kept"] = kept;
        entry["dropped"] = static_cast<int64_t>(rows.size()) - kept;
        st.rows_out += kept;
        report_eps.push_back(entry);
    }
    SVLA_TRY(out.close());
    ojson report;
    report["csv"] = o.csv;
    report["responses"] = o.responses_dir;
    report["out_csv"] = o.out_csv;
    report["episodes"] = st.episodes;
    report["applied"] = st.applied;
    report["refused"] = st.refused;
    report["no_response"] = st.no_response;
    report["rows_in"] = st.rows_in;
    report["rows_out"] = st.rows_out;
    report["per_episode"] = report_eps;
    OutFile rf;
    SVLA_TRY(rf.open(o.report.empty() ? o.out_csv + ".report.json" : o.report));
    SVLA_TRY(rf.write(report.dump(2, ' ', false, ojson::error_handler_t::replace)));
    SVLA_TRY(rf.write("\n"));
    SVLA_TRY(rf.close());
    return st;
}

}  // namespace svla::tools::keysteps
