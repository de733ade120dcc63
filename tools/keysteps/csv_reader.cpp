// svla-keysteps — the CSV episode form: one row per step, rows of an episode together and in order.
//
// Header (any order; other columns are ignored):
//   episode_id (or episode, episode_index)   required; a new value starts a new episode
//   step                                     optional; if present it must run 0, 1, 2, ... per episode
//   action_0 .. action_{D-1}                 required, D >= 1 consecutive columns from action_0
//   language_instruction (or instruction), image (or image_path, image_0),
//   episode_name, task_name, task, name      optional, taken from each episode's first row
// Quoting follows RFC 4180 (fields in double quotes may hold commas, quotes and newlines).
#include <charconv>
#include <cstring>
#include <unordered_set>

#include "tools/keysteps/csv.h"

namespace svla::tools::keysteps {


Status read_csv_episodes(const ByteSource& src, const ReadOptions& options, const EpisodeSink& sink) {
    CsvReader records(src);
    std::vector<std::string> header, row;
    SVLA_ASSIGN_OR_RETURN(bool have_header, records.next(header));
    if (!have_header) return Error::make(ErrorCode::kCorrupt, "%s: empty CSV (no header)", src.name().c_str());
    if (!header.empty() && header[0].size() >= 3 && header[0].compare(0, 3, "\xEF\xBB\xBF") == 0) header[0].erase(0, 3);
    const int col_ep = csv_column(header, {"episode_id", "episode", "episode_index"});
    if (col_ep < 0) return Error::make(ErrorCode::kCorrupt, "%s: no episode_id column", src.name().c_str());
    std::vector<int> col_action;
    for (int d = 0;; ++d) {
        int c = csv_column(header, {("action_" + std::to_string(d)).c_str()});
        if (c < 0) break;
        col_action.push_back(c);
        if (static_cast<int>(col_action.size()) > options.max_dims)
            return Error::make(ErrorCode::kUnsupported, "%s: more than %d action columns", src.name().c_str(), options.max_dims);
    }
    if (col_action.empty()) return Error::make(ErrorCode::kCorrupt, "%s: no action_0 .. action_N columns", src.name().c_str());
    const int col_step = csv_column(header, {"step"});
    const int col_instr = csv_column(header, {"language_instruction", "instruction"});
    const int col_image = csv_column(header, {"image", "image_path", "image_0"});
    const int col_names[4] = {csv_column(header, {"episode_name"}), csv_column(header, {"task_name"}), csv_column(header, {"task"}),
                              csv_column(header, {"name"})};

    Episode ep;
    std::string current_id;
    bool open = false;
    int64_t count = 0;
    std::unordered_set<std::string> finished;
    auto flush = [&]() -> Status {
        if (!open) return Status();
        open = false;
        finished.insert(current_id);
        SVLA_TRY(check_episode_shape(ep, options, src.name() + ": episode " + current_id));
        SVLA_TRY(sink(ep));
        ++count;
        return Status();
    };
    for (;;) {
        SVLA_ASSIGN_OR_RETURN(bool more, records.next(row));
        if (!more) break;
        if (row.size() == 1 && row[0].empty()) continue;  // blank line
        if (row.size() != header.size())
            return Error::make(ErrorCode::kCorrupt, "%s: line %llu has %zu fields, the header has %zu", src.name().c_str(),
                               records.line(), row.size(), header.size());
        const std::string& id = row[static_cast<size_t>(col_ep)];
        if (!open || id != current_id) {
            SVLA_TRY(flush());
            if (options.limit >= 0 && count >= options.limit) return Status();
            if (finished.count(id))
                return Error::make(ErrorCode::kCorrupt, "%s: line %llu: rows of episode '%s' are not contiguous",
                                   src.name().c_str(), records.line(), id.c_str());
            ep.clear();
            ep.index = count;
            ep.source_id = id;
            ep.dims = static_cast<int>(col_action.size());
            if (col_instr >= 0) ep.instruction = row[static_cast<size_t>(col_instr)];
            std::optional<std::string>* fields[4] = {&ep.episode_name, &ep.task_name, &ep.task, &ep.name};
            for (int i = 0; i < 4; ++i)
                if (col_names[i] >= 0) *fields[i] = row[static_cast<size_t>(col_names[i])];
            current_id = id;
            open = true;
        }
        if (col_step >= 0) {
            const std::string& s = row[static_cast<size_t>(col_step)];
            long long step = -1;
            auto r = std::from_chars(s.data(), s.data() + s.size(), step);
            if (r.ec != std::errc() || r.ptr != s.data() + s.size() || step != ep.steps)
                return Error::make(ErrorCode::kCorrupt, "%s: line %llu: step '%s' of episode '%s' should be %d",
                                   src.name().c_str(), records.line(), s.c_str(), id.c_str(), ep.steps);
        }
        for (size_t d = 0; d < col_action.size(); ++d) {
            const std::string& s = row[static_cast<size_t>(col_action[d])];
            const char* b = s.data();
            const char* e = s.data() + s.size();
            while (b < e && *b == ' ') ++b;
            if (b < e && *b == '+') ++b;
            double v = 0;
            auto r = std::from_chars(b, e, v);
            if (r.ec != std::errc() || r.ptr != e)
                return Error::make(ErrorCode::kCorrupt, "%s: line %llu: action_%zu '%s' is not a number", src.name().c_str(),
                                   records.line(), d, s.c_str());
            ep.action.push_back(v);
        }
        if (col_image >= 0) ep.image_paths.push_back(row[static_cast<size_t>(col_image)]);
        ++ep.steps;
        if (static_cast<uint64_t>(ep.steps) > options.max_steps)
            return Error::make(ErrorCode::kUnsupported, "%s: episode '%s' has more than %llu steps", src.name().c_str(),
                               id.c_str(), static_cast<unsigned long long>(options.max_steps));
    }
    return flush();
}

}  // namespace svla::tools::keysteps
