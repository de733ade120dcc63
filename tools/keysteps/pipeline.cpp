// svla-keysteps — `extract` (see pipeline.h): one pass over the episodes, rows written as they come.
#include "tools/keysteps/pipeline.h"

#include <nlohmann/json.hpp>

#include <charconv>
#include <chrono>
#include <cmath>

#include "tools/keysteps/plot.h"
#include "tools/keysteps/pyformat.h"
#include "tools/keysteps/textio.h"

namespace svla::tools::keysteps {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

const std::vector<std::string> kTripletColumns = {
    "episode_id", "keystep_type", "change_point", "idx_first", "idx_before", "idx_keystep", "step_first",
    "step_before", "step_keystep", "gripper_before", "gripper_after", "action_first", "action_before",
    "action_keystep", "pos_delta_keystep", "rot_delta_keystep", "lookahead_used", "binarize_mode",
    "found_premove", "flip_enter_pos", "flip_enter_rot", "still_pos_thr", "still_rot_thr"};

std::vector<std::string> libero_columns() {
    std::vector<std::string> c = kTripletColumns;
    c.insert(c.begin() + 1, "episode_name");
    return c;
}

const std::vector<std::string> kRealColumns = {
    "episode_id", "ep_name", "step_keystep", "type", "idx_before", "idx_keystep", "step_before", "gripper_before",
    "gripper_after", "pos_delta_keystep", "rot_delta_keystep", "found_premove", "lookahead_used", "binarize_mode",
    "action", "gripper", "image"};

void append_header(std::string& out, const std::vector<std::string>& cols) {
    for (size_t i = 0; i < cols.size(); ++i) {
        if (i) out.push_back(',');
        out += cols[i];
    }
    out.push_back('\n');
}

// One CSV record, field by field, with the separators and quoting pandas would write.
class CsvRow {
public:
    explicit CsvRow(std::string& out) : out_(out) {}
    CsvRow& text(std::string_view s) {
        sep();
        append_csv_field(out_, s);
        return *this;
    }
    CsvRow& token(std::string_view s) {  // a word that never needs quoting
        sep();
        out_.append(s);
        return *this;
    }
    CsvRow& integer(long long v) {
        char buf[24];
        auto r = std::to_chars(buf, buf + sizeof buf, v);
        return token(std::string_view(buf, static_cast<size_t>(r.ptr - buf)));
    }
    CsvRow& number(double v) {
        sep();
        append_pandas_float(out_, v);
        return *this;
    }
    CsvRow& boolean(bool b) { return token(b ? "True" : "False"); }
    void end() { out_.push_back('\n'); }

private:
    void sep() {
        if (!first_) out_.push_back(',');
        first_ = false;
    }
    std::string& out_;
    bool first_ = true;
};

const double* action_row(const Episode& ep, int step) { return ep.action.data() + static_cast<size_t>(step) * ep.dims; }

// One triplets_manifest.csv row (structured_frames_extract.py, manifest_rows.append).
void append_triplet_row(std::string& out, std::string& scratch, const Episode& ep, const std::string& name, bool libero,
                        const Keystep& k, const EpisodeResult& r, int64_t row0) {
    CsvRow row(out);
    row.integer(ep.index);
    if (libero) row.text(name);
    row.token(keystep_type_name(k.type)).integer(k.change_point);
    row.integer(row0).integer(row0 + k.step_before).integer(row0 + k.step_keystep);
    row.integer(0).integer(k.step_before).integer(k.step_keystep);
    row.integer(k.gripper_before).integer(k.gripper_after);
    for (int step : {0, k.step_before, k.step_keystep}) {
        scratch.clear();
        append_json_float_list(scratch, action_row(ep, step), ep.dims);
        row.text(scratch);
    }
    row.number(k.pos_delta).number(k.rot_delta).integer(k.lookahead_used);
    row.token(binarize_mode_name(r.mode)).boolean(k.found_premove);
    row.number(r.thresholds.flip_enter_pos).number(r.thresholds.flip_enter_rot);
    row.number(r.thresholds.still_pos).number(r.thresholds.still_rot);
    row.end();
}

// One keysteps.csv row (extract_real_robot.py, cols_order).
void append_real_row(std::string& out, std::string& scratch, const Episode& ep, const std::string& name, const Keystep& k,
                     int64_t row0) {
    CsvRow row(out);
    row.integer(ep.index).text(name).integer(k.step_keystep).token(keystep_type_name(k.type));
    row.integer(row0 + k.step_before).integer(row0 + k.step_keystep).integer(k.step_before);
    row.integer(k.gripper_before).integer(k.gripper_after).number(k.pos_delta).number(k.rot_delta);
    row.boolean(k.found_premove).integer(k.lookahead_used).token("gt0");
    scratch.clear();
    append_numpy_array_str(scratch, action_row(ep, k.step_keystep), ep.dims);
    row.text(scratch).number(action_row(ep, k.step_keystep)[ep.dims - 1]);
    row.text(ep.image_paths.empty() ? std::string_view() : std::string_view(ep.image_paths[static_cast<size_t>(k.step_keystep)]));
    row.end();
}

void append_kv(std::string& out, const char* key, const std::string& raw_value, bool last = false) {
    out += "  ";
    append_json_string(out, key);
    out += ": ";
    out += raw_value;
    out += last ? "\n" : ",\n";
}

std::string json_str(const std::string& s) {
    std::string o;
    append_json_string(o, s);
    return o;
}

std::string params_json(const Params& p, const ExtractOptions& o, const char* indent) {
    std::string s = "{\n";
    std::string in = std::string(indent) + "  ";
    auto kv = [&](const std::string& k, const std::string& v) {
        s += in;
        append_json_string(s, k);
        s += ": " + v + ",\n";
    };
    kv("preset", json_str(p.preset));
    kv("logic", json_str(logic_name(p.logic)));
    kv("dataset", json_str(o.input));
    kv("out_dir", json_str(o.out_dir));
    kv("test", o.test_mode ? "true" : "false");
    kv("norm_stats", o.norm ? json_str(o.norm->key) : "null");
    const auto& flags = param_flags();
    for (size_t i = 0; i < flags.size(); ++i) {
        s += in;
        append_json_string(s, flags[i].name);
        s += ": " + param_value_text(p, flags[i]) + (i + 1 < flags.size() ? ",\n" : "\n");
    }
    s += std::string(indent) + "}";
    return s;
}

}  // namespace

const std::vector<std::string>& triplets_columns(bool libero) {
    static const std::vector<std::string> lib = libero_columns();
    return libero ? lib : kTripletColumns;
}
const std::vector<std::string>& real_columns() { return kRealColumns; }

std::string libero_episode_name(const Episode& ep) {
    if (ep.episode_name) return *ep.episode_name;
    if (ep.task_name) return *ep.task_name;
    return std::to_string(ep.index);
}

std::string real_episode_name(const Episode& ep) {
    for (const auto* f : {&ep.episode_name, &ep.task_name, &ep.task, &ep.name})
        if (*f && !(*f)->empty()) return **f;
    return "ep_" + std::to_string(ep.index);
}

std::string instruction_of(const Episode& ep) {
    if (!ep.instruction.empty()) return ep.instruction;
    for (const auto* f : {&ep.task, &ep.task_name, &ep.episode_name, &ep.name})
        if (*f && !(*f)->empty()) return **f;
    return "episode_" + std::to_string(ep.index);
}

Result<NormStats> load_norm_stats(const std::string& path, const std::string& key) {
    SVLA_ASSIGN_OR_RETURN(std::string text, read_file(path, 16u << 20));
    nlohmann::json doc = nlohmann::json::parse(text, nullptr, false);
    if (doc.is_discarded() || !doc.is_object())
        return Error::make(ErrorCode::kCorrupt, "%s: not a JSON object", path.c_str());
    NormStats ns;
    const nlohmann::json* node = &doc;
    auto it = doc.find("norm_stats");
    if (it != doc.end()) {
        if (!it->is_object() || it->empty())
            return Error::make(ErrorCode::kCorrupt, "%s: 'norm_stats' is not a non-empty object", path.c_str());
        auto entry = key.empty() ? it->begin() : it->find(key);
        if (entry == it->end()) return Error::make(ErrorCode::kNotFound, "%s: no norm_stats entry '%s'", path.c_str(), key.c_str());
        ns.key = entry.key();
        node = &entry.value();
    } else {
        ns.key = key.empty() ? "(flat)" : key;
    }
    auto vec = [&](const char* name, std::vector<double>& out) -> Status {
        auto v = node->find(name);
        if (v == node->end() || !v->is_array())
            return Error::make(ErrorCode::kCorrupt, "%s: '%s' missing or not a list", path.c_str(), name);
        for (const auto& x : *v) {
            if (!x.is_number()) return Error::make(ErrorCode::kCorrupt, "%s: '%s' holds a non-number", path.c_str(), name);
            out.push_back(x.get<double>());
        }
        return Status();
    };
    if (!node->is_object()) return Error::make(ErrorCode::kCorrupt, "%s: statistics entry is not an object", path.c_str());
    SVLA_TRY(vec("q01", ns.q01));
    SVLA_TRY(vec("q99", ns.q99));
    if (ns.q01.size() != ns.q99.size() || ns.q01.empty())
        return Error::make(ErrorCode::kCorrupt, "%s: q01 has %zu values, q99 %zu", path.c_str(), ns.q01.size(), ns.q99.size());
    return ns;
}

Status normalize_actions(std::vector<double>& action, int steps, int dims, const NormStats& st) {
    if (steps == 0) return Status();
    if (static_cast<size_t>(dims) != st.q01.size())
        return Error::make(ErrorCode::kInvalidArgument, "norm stats '%s' have %zu dimensions, the actions %d", st.key.c_str(),
                           st.q01.size(), dims);
    for (int t = 0; t < steps; ++t) {
        for (int d = 0; d < dims; ++d) {
            double& a = action[static_cast<size_t>(t) * dims + d];
            const double q01 = st.q01[static_cast<size_t>(d)], q99 = st.q99[static_cast<size_t>(d)];
            const double diff = a - q01;
            const double scaled = 2 * diff;
            const double range = (q99 - q01) + 1e-8;
            double v = scaled / range - 1;
            if (!std::isnan(v)) v = v < -1 ? -1 : (v > 1 ? 1 : v);
            a = v;
        }
    }
    return Status();
}

namespace {

// The keystep types a summary reports: the real-robot logic has no backfill, the others report up to
// (not including) the gap fills, as the references do.
bool reported_type(int t, bool real) {
    return real ? t != static_cast<int>(KeystepType::kBackfill) : t < static_cast<int>(KeystepType::kGapFill);
}

// {"name": count, ...} of the reported keystep types.
std::string json_type_counts(const std::array<int64_t, kKeystepTypeCount>& counts, bool real) {
    std::string out = "{";
    for (int t = 0; t < kKeystepTypeCount; ++t) {
        if (!reported_type(t, real)) continue;
        out += out.size() > 1 ? ", " : "";
        append_json_string(out, keystep_type_name(static_cast<KeystepType>(t)));
        out += ": " + std::to_string(counts[static_cast<size_t>(t)]);
    }
    return out + "}";
}

// One pass of `extract`: the CSV and the per-episode summary entries, written as episodes arrive.
class ExtractPass {
public:
    ExtractPass(const ExtractOptions& o, const std::string& image_root)
        : o_(o), real_(o.params.logic == Logic::kReal), libero_(o.params.logic == Logic::kLibero), extractor_(o.params),
          image_root_(image_root) {}

    Status open(const std::string& episodes_tmp) {
        SVLA_TRY(csv_.open(join_path(o_.out_dir, real_ ? "keysteps.csv" : "triplets_manifest.csv")));
        append_header(csv_.buffer(), real_ ? kRealColumns : triplets_columns(libero_));
        return episodes_json_.open(episodes_tmp);
    }

    Status episode(Episode& ep) {
        ++st_.episodes_read;
        begin_entry(ep);
        if (ep.steps == 0 || ep.dims < (real_ ? 6 : 7)) return skip(ep);
        if (o_.norm) SVLA_TRY(normalize_actions(ep.action, ep.steps, ep.dims, *o_.norm));
        const EpisodeResult& r = detect(ep);
        SVLA_TRY(write_rows(ep, r));
        end_entry(r);
        SVLA_TRY(episodes_json_.maybe_flush());
        SVLA_TRY(plot(ep, r));
        row0_ += ep.steps;
        return Status();
    }

    Status close() {
        SVLA_TRY(csv_.close());
        return episodes_json_.close();
    }
    void abandon() { episodes_json_.close().ok(); }
    ExtractStats& stats() { return st_; }

private:
    void begin_entry(const Episode& ep) {
        std::string& ej = episodes_json_.buffer();
        ej += first_entry_ ? "\n    " : ",\n    ";
        first_entry_ = false;
        ej += "{\"episode_id\": ";
        append_json_string(ej, std::to_string(ep.index));
        ej += ", \"steps\": " + std::to_string(ep.steps);
    }

    // An episode with no steps, or (real logic) too few action dimensions, is listed as skipped.
    Status skip(const Episode& ep) {
        if (ep.steps > 0 && !real_)
            return Error::make(ErrorCode::kInvalidArgument,
                               "%s: episode %lld has %d action dimensions; the %s logic needs [T, >= 7] (gripper last)",
                               o_.input.c_str(), static_cast<long long>(ep.index), ep.dims, logic_name(o_.params.logic));
        ++st_.episodes_skipped;
        episodes_json_.buffer() += ep.steps == 0 ? ", \"skipped\": \"no steps\"}" : ", \"skipped\": \"fewer than 6 action dimensions\"}";
        return episodes_json_.maybe_flush();
    }

    const EpisodeResult& detect(const Episode& ep) {
        a32_.resize(ep.action.size());
        for (size_t i = 0; i < a32_.size(); ++i) a32_[i] = static_cast<float>(ep.action[i]);
        const auto t0 = Clock::now();
        const EpisodeResult& r = extractor_.run(a32_.data(), ep.steps, ep.dims, ep.action.data());
        st_.seconds_extract += seconds_since(t0);
        ++st_.episodes_detected;
        st_.steps += ep.steps;
        for (int i = 0; i < kRuleCount; ++i) st_.rules[static_cast<size_t>(i)] += r.rules[static_cast<size_t>(i)];
        return r;
    }

    Status write_rows(const Episode& ep, const EpisodeResult& r) {
        const auto t1 = Clock::now();
        const std::string name = real_ ? real_episode_name(ep) : libero_ ? libero_episode_name(ep) : std::string();
        for (const Keystep& k : r.keysteps) {
            if (real_)
                append_real_row(csv_.buffer(), cell_, ep, name, k, row0_);
            else
                append_triplet_row(csv_.buffer(), cell_, ep, name, libero_, k, r, row0_);
            ++st_.counts[static_cast<size_t>(k.type)];
            ++st_.rows;
        }
        SVLA_TRY(csv_.maybe_flush());
        st_.seconds_write += seconds_since(t1);
        return Status();
    }

    void end_entry(const EpisodeResult& r) {
        std::string& ej = episodes_json_.buffer();
        ej += ", \"binarize_mode\": \"";
        ej += binarize_mode_name(r.mode);
        ej += "\", \"change_points\": " + std::to_string(r.raw_change_points.size());
        if (r.skipped) ej += ", \"skipped\": \"too many change points\"";
        for (int t = 0; t < kKeystepTypeCount; ++t) {
            if (!reported_type(t, real_)) continue;
            ej += ", \"";
            ej += keystep_type_name(static_cast<KeystepType>(t));
            ej += "\": " + std::to_string(r.counts[static_cast<size_t>(t)]);
        }
        ej += "}";
        if (r.skipped) ++st_.episodes_skipped;
    }

    // The episode's SVG and keystep contact sheet, up to --plot-limit episodes.
    Status plot(const Episode& ep, const EpisodeResult& r) {
        if (o_.plot_dir.empty() || (o_.plot_limit >= 0 && st_.plots >= o_.plot_limit)) return Status();
        const std::string stem = join_path(o_.plot_dir, "episode_" + std::to_string(ep.index));
        std::string title = "episode " + std::to_string(ep.index);
        if (!ep.instruction.empty()) title += ": " + ep.instruction;
        SVLA_TRY(write_episode_svg(stem + ".svg", title, extractor_, r));
        Status sheet = write_contact_sheet(stem + "_keysteps.jpg", ep, r, image_root_);
        if (!sheet.ok() && sheet.code() != ErrorCode::kNotFound) return sheet;
        ++st_.plots;
        return Status();
    }

    const ExtractOptions& o_;
    const bool real_, libero_;
    Extractor extractor_;
    const std::string image_root_;
    OutFile csv_, episodes_json_;
    ExtractStats st_;
    int64_t row0_ = 0;      // global index of this episode's first row in the flattened dataset
    std::vector<float> a32_;
    std::string cell_;      // scratch for JSON lists / array text
    bool first_entry_ = true;
};

// summary.json's keys before the per-episode list: the reference's first, then svla's (counts, rules).
std::string summary_head(const ExtractOptions& o, const ExtractStats& st) {
    const Params& p = o.params;
    const bool real = p.logic == Logic::kReal;
    std::string s = "{\n";
    if (real) {
        append_kv(s, "total_episodes", std::to_string(st.episodes_detected));
        append_kv(s, "total_extracted_frames", std::to_string(st.rows));
        // value_counts(): most frequent first.
        std::vector<int> order;
        for (int t = 0; t < kKeystepTypeCount; ++t)
            if (st.counts[static_cast<size_t>(t)] > 0) order.push_back(t);
        std::stable_sort(order.begin(), order.end(),
                         [&](int a, int b) { return st.counts[static_cast<size_t>(a)] > st.counts[static_cast<size_t>(b)]; });
        std::string b = "{";
        for (size_t i = 0; i < order.size(); ++i) {
            b += i ? ", " : "";
            append_json_string(b, keystep_type_name(static_cast<KeystepType>(order[i])));
            b += ": " + std::to_string(st.counts[static_cast<size_t>(order[i])]);
        }
        b += "}";
        append_kv(s, "breakdown", b);
    } else {
        append_kv(s, "datasets", json_str(p.preset));
        append_kv(s, "logic_profile", json_str(logic_name(p.logic)));
        append_kv(s, "dataset", json_str(o.input));
        append_kv(s, "episodes_detected", std::to_string(st.episodes_detected));
        append_kv(s, "triplets", std::to_string(st.rows));
        append_kv(s, "out_root", json_str(o.out_dir));
        append_kv(s, "test_mode", o.test_mode ? "true" : "false");
    }
    append_kv(s, "params", params_json(p, o, "  "));
    append_kv(s, "counts", json_type_counts(st.counts, real));
    append_kv(s, "episodes_read", std::to_string(st.episodes_read));
    append_kv(s, "episodes_skipped", std::to_string(st.episodes_skipped));
    std::string rules = "{";
    for (int i = 0; i < kRuleCount; ++i) {
        rules += i ? ", " : "";
        append_json_string(rules, rule_name(static_cast<Rule>(i)));
        rules += ": " + std::to_string(st.rules[static_cast<size_t>(i)]);
    }
    rules += "}";
    append_kv(s, "rules_fired", rules);
    return s + "  \"episodes\": [";
}

// Appends the whole of `path` to `out`, a MiB at a time.
Status append_file_to(OutFile& out, const std::string& path) {
    SVLA_ASSIGN_OR_RETURN(std::unique_ptr<ByteSource> part, open_file_source(path));
    std::string chunk;
    for (uint64_t off = 0; off < part->size();) {
        size_t n = static_cast<size_t>(std::min<uint64_t>(1 << 20, part->size() - off));
        chunk.resize(n);
        SVLA_TRY(part->read_at(off, chunk.data(), n));
        SVLA_TRY(out.write(chunk));
        off += n;
    }
    return Status();
}

// summary.json: the head, then the per-episode entries streamed to episodes_tmp during the pass.
Status write_summary(const ExtractOptions& o, const ExtractStats& st, const std::string& episodes_tmp) {
    OutFile summary;
    SVLA_TRY(summary.open(join_path(o.out_dir, "summary.json")));
    summary.buffer() = summary_head(o, st);
    SVLA_TRY(summary.flush());
    SVLA_TRY(append_file_to(summary, episodes_tmp));
    std::remove(episodes_tmp.c_str());
    summary.buffer() += st.episodes_read ? "\n  ]\n}\n" : "]\n}\n";
    return summary.close();
}

}  // namespace

Result<ExtractStats> run_extract(const ExtractOptions& o) {
    const auto t_start = Clock::now();
    SVLA_TRY(validate(o.params));
    const bool real = o.params.logic == Logic::kReal;
    SVLA_TRY(make_dirs(o.out_dir));
    if (!o.plot_dir.empty()) SVLA_TRY(make_dirs(o.plot_dir));

    ReadOptions ro = o.read;
    if (o.test_mode) ro.limit = ro.limit >= 0 ? std::min<int64_t>(ro.limit, real ? 5 : 10) : (real ? 5 : 10);
    ro.load_image_bytes = ro.load_image_bytes || !o.plot_dir.empty();
    const std::string image_root = o.image_root.empty() ? parent_dir(o.input) : o.image_root;

    ExtractPass pass(o, image_root);
    const std::string episodes_tmp = join_path(o.out_dir, ".summary-episodes.tmp");
    SVLA_TRY(pass.open(episodes_tmp));
    Status read_status = read_episodes(o.input, ro, [&](Episode& ep) { return pass.episode(ep); });
    if (!read_status.ok()) {
        pass.abandon();
        std::remove(episodes_tmp.c_str());
        return read_status;
    }
    SVLA_TRY(pass.close());
    SVLA_TRY(write_summary(o, pass.stats(), episodes_tmp));
    ExtractStats st = pass.stats();
    st.seconds_total = seconds_since(t_start);
    return st;
}

}  // namespace svla::tools::keysteps
