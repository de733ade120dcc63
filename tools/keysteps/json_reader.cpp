// svla-keysteps — the JSON episode form, read as a stream of SAX events (nlohmann-json), so a file of
// any size is parsed one episode at a time.
//
// Layout: {"episodes": [ {...}, ... ], <other keys ignored>} or a top-level list of episode objects.
// Episode keys read: action (list of per-step number lists), image_0_files (alias: image), the
// instruction (language_instruction, instruction, task_instruction, text), episode_id, and the names
// episode_name / task_name / task / name. Every other key is skipped whatever its value.
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <iterator>

#include "tools/keysteps/episode.h"

namespace svla::tools::keysteps {

namespace {

// The file in 256 KiB chunks, read through an input iterator: nlohmann's iterator adapter inlines
// the per-character step (an istream adapter costs a virtual call per byte).
class ChunkReader {
public:
    explicit ChunkReader(const ByteSource& src)
        : src_(src), buf_(static_cast<size_t>(std::min<uint64_t>(1 << 18, src.size() + 1))) {}
    const Status& status() const { return status_; }
    bool at_end() {
        if (pos_ < len_) return false;
        const uint64_t left = src_.size() - offset_;
        if (left == 0 || !status_.ok()) return true;
        len_ = static_cast<size_t>(std::min<uint64_t>(left, buf_.size()));
        status_ = src_.read_at(offset_, buf_.data(), len_);
        if (!status_.ok()) {
            len_ = 0;
            return true;
        }
        offset_ += len_;
        pos_ = 0;
        return false;
    }
    char peek() const { return buf_[pos_]; }
    void advance() { ++pos_; }

private:
    const ByteSource& src_;
    std::vector<char> buf_;
    size_t pos_ = 0, len_ = 0;
    uint64_t offset_ = 0;
    Status status_;
};

class ChunkIterator {
public:
    using iterator_category = std::input_iterator_tag;
    using value_type = char;
    using difference_type = std::ptrdiff_t;
    using pointer = const char*;
    using reference = char;

    ChunkIterator() = default;  // the end
    explicit ChunkIterator(ChunkReader* r) : r_(r) {}
    char operator*() const { return r_->peek(); }
    ChunkIterator& operator++() {
        r_->advance();
        return *this;
    }
    bool operator==(const ChunkIterator& o) const { return done() == o.done(); }
    bool operator!=(const ChunkIterator& o) const { return !(*this == o); }

private:
    bool done() const { return r_ == nullptr || r_->at_end(); }
    ChunkReader* r_ = nullptr;
};

class EpisodeSax {
public:
    using json = nlohmann::json;
    EpisodeSax(const ByteSource& src, const ReadOptions& options, const EpisodeSink& sink)
        : src_(src), options_(options), sink_(sink) {}

    Status status() const { return status_; }
    bool stopped() const { return stopped_; }
    bool saw_episode_list() const { return saw_list_; }

    // --- nlohmann SAX interface -------------------------------------------------------------------
    bool null() { return scalar(Value::kNull, 0, nullptr); }
    bool boolean(bool) { return scalar(Value::kOther, 0, nullptr); }
    bool number_integer(json::number_integer_t v) { return scalar(Value::kNumber, static_cast<double>(v), nullptr); }
    bool number_unsigned(json::number_unsigned_t v) { return scalar(Value::kNumber, static_cast<double>(v), nullptr); }
    bool number_float(json::number_float_t v, const json::string_t&) { return scalar(Value::kNumber, v, nullptr); }
    bool string(json::string_t& s) { return scalar(Value::kString, 0, &s); }
    bool binary(json::binary_t&) { return scalar(Value::kOther, 0, nullptr); }

    bool start_object(std::size_t) {
        switch (top()) {
            case Frame::kRoot: return push(Frame::kTopObject);
            case Frame::kEpisodeList:
                begin_episode();
                return push(Frame::kEpisode);
            case Frame::kTopObject:
            case Frame::kEpisode:
                if (top() == Frame::kTopObject && key_ == Key::kEpisodes)
                    return fail(ErrorCode::kCorrupt, "'episodes' must be a list, not an object");
                if (top() == Frame::kEpisode && key_ != Key::kOther && key_ != Key::kNone)
                    return fail(ErrorCode::kCorrupt, "episode %lld: '%s' must not be an object",
                                static_cast<long long>(ep_.index), key_text_.c_str());
                return push(Frame::kSkip);
            case Frame::kSkip: return push(Frame::kSkip);
            default: return fail(ErrorCode::kCorrupt, "episode %lld: unexpected object inside '%s'",
                                 static_cast<long long>(ep_.index), key_text_.c_str());
        }
    }
    bool end_object() {
        Frame f = top();
        stack_.pop_back();
        if (f == Frame::kEpisode) return finish_episode();
        return true;
    }
    bool start_array(std::size_t) {
        switch (top()) {
            case Frame::kRoot:
                saw_list_ = true;
                return push(Frame::kEpisodeList);
            case Frame::kTopObject:
                if (key_ == Key::kEpisodes) {
                    saw_list_ = true;
                    return push(Frame::kEpisodeList);
                }
                return push(Frame::kSkip);
            case Frame::kEpisode:
                if (key_ == Key::kAction) return push(Frame::kActionRows);
                if (key_ == Key::kImages) return push(Frame::kStringList);
                if (key_ == Key::kOther) return push(Frame::kSkip);
                return fail(ErrorCode::kCorrupt, "episode %lld: '%s' must not be a list", static_cast<long long>(ep_.index),
                            key_text_.c_str());
            case Frame::kActionRows:
                row_len_ = 0;
                return push(Frame::kActionRow);
            case Frame::kSkip: return push(Frame::kSkip);
            case Frame::kEpisodeList:
                return fail(ErrorCode::kCorrupt, "episodes[%lld] must be an object, not a list",
                            static_cast<long long>(next_index_));
            default:
                return fail(ErrorCode::kCorrupt, "episode %lld: nested list inside '%s'", static_cast<long long>(ep_.index),
                            key_text_.c_str());
        }
    }
    bool end_array() {
        Frame f = top();
        stack_.pop_back();
        if (f == Frame::kActionRow) {
            if (ep_.steps == 0) {
                ep_.dims = row_len_;
                if (row_len_ == 0) return fail(ErrorCode::kCorrupt, "episode %lld: action row 0 is empty", static_cast<long long>(ep_.index));
            } else if (row_len_ != ep_.dims) {
                return fail(ErrorCode::kCorrupt, "episode %lld: action row %d has %d values, row 0 has %d",
                            static_cast<long long>(ep_.index), ep_.steps, row_len_, ep_.dims);
            }
            ++ep_.steps;
            if (static_cast<uint64_t>(ep_.steps) > options_.max_steps)
                return fail(ErrorCode::kUnsupported, "episode %lld: more than %llu steps", static_cast<long long>(ep_.index),
                            static_cast<unsigned long long>(options_.max_steps));
        }
        return true;
    }
    bool key(json::string_t& k) {
        key_text_ = k;
        if (top() == Frame::kTopObject) {
            key_ = k == "episodes" ? Key::kEpisodes : Key::kOther;
            return true;
        }
        if (top() != Frame::kEpisode) return true;
        if (k == "action") key_ = Key::kAction;
        else if (k == "image_0_files" || k == "image") key_ = Key::kImages;
        else if ((key_rank_ = instruction_rank(k)) > 0) key_ = Key::kInstruction;
        else if (k == "episode_id") key_ = Key::kEpisodeId;
        else if (k == "episode_name") key_ = Key::kEpisodeName;
        else if (k == "task_name") key_ = Key::kTaskName;
        else if (k == "task") key_ = Key::kTask;
        else if (k == "name") key_ = Key::kName;
        else key_ = Key::kOther;
        if (key_ == Key::kAction && have_action_) return fail(ErrorCode::kCorrupt, "episode %lld: 'action' given twice", static_cast<long long>(ep_.index));
        if (key_ == Key::kAction) have_action_ = true;
        if (key_ == Key::kImages) ep_.image_paths.clear();
        return true;
    }
    bool parse_error(std::size_t position, const std::string&, const nlohmann::detail::exception& ex) {
        status_ = Error::make(ErrorCode::kCorrupt, "%s: JSON error at byte %zu: %s", src_.name().c_str(), position, ex.what());
        return false;
    }

private:
    enum class Frame : uint8_t { kRoot, kTopObject, kEpisodeList, kEpisode, kActionRows, kActionRow, kStringList, kSkip };
    enum class Key : uint8_t { kNone, kEpisodes, kAction, kImages, kInstruction, kEpisodeId, kEpisodeName, kTaskName, kTask, kName, kOther };
    enum class Value : uint8_t { kNull, kNumber, kString, kOther };

    static int instruction_rank(const std::string& k) {
        if (k == "language_instruction") return 1;
        if (k == "instruction") return 2;
        if (k == "task_instruction") return 3;
        if (k == "text") return 4;
        return 0;
    }
    Frame top() const { return stack_.empty() ? Frame::kRoot : stack_.back(); }
    bool push(Frame f) {
        stack_.push_back(f);
        return true;
    }
    [[gnu::format(printf, 3, 4)]] bool fail(ErrorCode code, const char* fmt, ...) {
        char msg[200];
        va_list ap;
        va_start(ap, fmt);
        std::vsnprintf(msg, sizeof msg, fmt, ap);
        va_end(ap);
        status_ = Error::make(code, "%s: %s", src_.name().c_str(), msg);
        return false;
    }

    bool scalar(Value kind, double number, std::string* text) {
        switch (top()) {
            case Frame::kRoot: return fail(ErrorCode::kCorrupt, "the top level must be an object or a list of episodes");
            case Frame::kTopObject:
                if (key_ == Key::kEpisodes) return fail(ErrorCode::kCorrupt, "'episodes' must be a list");
                return true;
            case Frame::kEpisodeList:
                return fail(ErrorCode::kCorrupt, "episodes[%lld] must be an object", static_cast<long long>(next_index_));
            case Frame::kSkip: return true;
            case Frame::kActionRows:
                return fail(ErrorCode::kCorrupt, "episode %lld: 'action' must be a list of per-step lists",
                            static_cast<long long>(ep_.index));
            case Frame::kActionRow:
                if (kind != Value::kNumber)
                    return fail(ErrorCode::kCorrupt, "episode %lld: action[%d][%d] is not a number",
                                static_cast<long long>(ep_.index), ep_.steps, row_len_);
                if (row_len_ >= options_.max_dims)
                    return fail(ErrorCode::kUnsupported, "episode %lld: action rows longer than %d values",
                                static_cast<long long>(ep_.index), options_.max_dims);
                ep_.action.push_back(number);
                ++row_len_;
                return true;
            case Frame::kStringList:
                if (kind == Value::kString) ep_.image_paths.push_back(*text);
                else if (kind == Value::kNull) ep_.image_paths.emplace_back();
                else return fail(ErrorCode::kCorrupt, "episode %lld: '%s' entries must be strings",
                                 static_cast<long long>(ep_.index), key_text_.c_str());
                return true;
            case Frame::kEpisode: return episode_field(kind, number, text);
        }
        return true;
    }

    bool episode_field(Value kind, double number, std::string* text) {
        auto want_string = [&](std::optional<std::string>& dst) {
            if (kind == Value::kString) dst = *text;
            else if (kind != Value::kNull)
                return fail(ErrorCode::kCorrupt, "episode %lld: '%s' must be a string", static_cast<long long>(ep_.index), key_text_.c_str());
            return true;
        };
        switch (key_) {
            case Key::kAction:
                return fail(ErrorCode::kCorrupt, "episode %lld: 'action' must be a list of per-step lists",
                            static_cast<long long>(ep_.index));
            case Key::kImages:
                if (kind == Value::kNull) return true;
                return fail(ErrorCode::kCorrupt, "episode %lld: '%s' must be a list of paths", static_cast<long long>(ep_.index),
                            key_text_.c_str());
            case Key::kInstruction:
                if (kind == Value::kString) {
                    if (key_rank_ < instruction_rank_) {  // language_instruction beats instruction beats ...
                        ep_.instruction = *text;
                        instruction_rank_ = key_rank_;
                    }
                } else if (kind != Value::kNull) {
                    return fail(ErrorCode::kCorrupt, "episode %lld: '%s' must be a string", static_cast<long long>(ep_.index),
                                key_text_.c_str());
                }
                return true;
            case Key::kEpisodeId:
                if (kind == Value::kString) ep_.source_id = *text;
                else if (kind == Value::kNumber && std::isfinite(number) && std::fabs(number) < 1e18) ep_.source_id = std::to_string(static_cast<long long>(number));
                return true;
            case Key::kEpisodeName: return want_string(ep_.episode_name);
            case Key::kTaskName: return want_string(ep_.task_name);
            case Key::kTask: return want_string(ep_.task);
            case Key::kName: return want_string(ep_.name);
            default: return true;
        }
    }

    void begin_episode() {
        ep_.clear();
        ep_.index = next_index_;
        have_action_ = false;
        instruction_rank_ = 99;
        key_ = Key::kNone;
    }

    bool finish_episode() {
        ++next_index_;
        key_ = Key::kNone;
        std::string where = src_.name() + ": episode " + std::to_string(ep_.index);
        if (!have_action_) return fail(ErrorCode::kCorrupt, "episode %lld has no 'action'", static_cast<long long>(ep_.index));
        if (!ep_.image_paths.empty() && ep_.image_paths.size() < static_cast<size_t>(ep_.steps))
            return fail(ErrorCode::kCorrupt, "episode %lld: %zu image paths for %d steps", static_cast<long long>(ep_.index),
                        ep_.image_paths.size(), ep_.steps);
        if (ep_.image_paths.size() > static_cast<size_t>(ep_.steps)) ep_.image_paths.resize(static_cast<size_t>(ep_.steps));
        Status s = check_episode_shape(ep_, options_, where);
        if (s.ok()) s = sink_(ep_);
        if (!s.ok()) {
            status_ = s;
            return false;
        }
        if (options_.limit >= 0 && next_index_ >= options_.limit) {
            stopped_ = true;
            return false;
        }
        return true;
    }

    const ByteSource& src_;
    const ReadOptions& options_;
    const EpisodeSink& sink_;
    std::vector<Frame> stack_;
    Key key_ = Key::kNone;
    std::string key_text_;
    Episode ep_;
    int64_t next_index_ = 0;
    int row_len_ = 0;
    int instruction_rank_ = 99;
    int key_rank_ = 0;
    bool have_action_ = false;
    bool saw_list_ = false;
    bool stopped_ = false;
    Status status_;
};

}  // namespace

Status read_json_episodes(const ByteSource& src, const ReadOptions& options, const EpisodeSink& sink) {
    if (options.limit == 0) return Status();
    ChunkReader reader(src);
    EpisodeSax sax(src, options, sink);
    bool ok = false;
    try {
        ok = nlohmann::json::sax_parse(ChunkIterator(&reader), ChunkIterator(), &sax);
    } catch (const std::exception& e) {
        return Error::make(ErrorCode::kCorrupt, "%s: JSON error: %s", src.name().c_str(), e.what());
    }
    if (!reader.status().ok()) return reader.status();
    if (sax.stopped()) return Status();
    if (!ok) {
        if (!sax.status().ok()) return sax.status();
        return Error::make(ErrorCode::kCorrupt, "%s: not valid JSON", src.name().c_str());
    }
    if (!sax.saw_episode_list())
        return Error::make(ErrorCode::kCorrupt, "%s: no 'episodes' list (expected {\"episodes\": [...]} or a list)",
                           src.name().c_str());
    return Status();
}

}  // namespace svla::tools::keysteps
