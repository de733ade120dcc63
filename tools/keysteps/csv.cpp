// svla-keysteps — RFC 4180 record reader (see csv.h).
#include "tools/keysteps/csv.h"

#include <algorithm>

namespace svla::tools::keysteps {

int CsvReader::fill() {
    if (pos_ < len_) return 1;
    uint64_t left = src_.size() - offset_;
    if (left == 0) return 0;
    len_ = static_cast<size_t>(std::min<uint64_t>(left, buf_.size()));
    status_ = src_.read_at(offset_, buf_.data(), len_);
    if (!status_.ok()) {
        len_ = 0;
        return 0;
    }
    offset_ += len_;
    pos_ = 0;
    return 1;
}

int CsvReader::get() {
    if (!fill()) return -1;
    char c = buf_[pos_++];
    if (raw_) raw_->push_back(c);
    return static_cast<unsigned char>(c);
}

int CsvReader::peek() { return fill() ? static_cast<unsigned char>(buf_[pos_]) : -1; }

Result<bool> CsvReader::next(std::vector<std::string>& fields, std::string* raw) {
    fields.clear();
    raw_ = raw;
    if (raw_) raw_->clear();
    ++line_;
    record_line_ = line_;
    int c = get();
    if (c < 0) {
        raw_ = nullptr;
        return status_.ok() ? Result<bool>(false) : Result<bool>(status_.error());
    }
    std::string field;
    bool quoted = false, after_quote = false;
    for (;; c = get()) {
        if (c < 0) {
            raw_ = nullptr;
            if (!status_.ok()) return status_.error();
            if (quoted)
                return Error::make(ErrorCode::kCorrupt, "%s: line %llu: unterminated quoted field", src_.name().c_str(), record_line_);
            fields.push_back(std::move(field));
            return true;
        }
        const char ch = static_cast<char>(c);
        if (quoted) {
            if (ch == '"') {
                if (peek() == '"') {
                    get();
                    field.push_back('"');
                } else {
                    quoted = false;
                    after_quote = true;
                }
            } else {
                if (ch == '\n') ++line_;
                field.push_back(ch);
            }
        } else if (ch == ',') {
            fields.push_back(std::move(field));
            field.clear();
            after_quote = false;
        } else if (ch == '\n' || ch == '\r') {
            if (ch == '\r' && peek() == '\n') get();
            fields.push_back(std::move(field));
            raw_ = nullptr;
            return true;
        } else if (ch == '"' && field.empty() && !after_quote) {
            quoted = true;
        } else if (after_quote) {
            raw_ = nullptr;
            return Error::make(ErrorCode::kCorrupt, "%s: line %llu: text after a closing quote", src_.name().c_str(), line_);
        } else {
            field.push_back(ch);
        }
        if (field.size() > (1u << 24)) {
            raw_ = nullptr;
            return Error::make(ErrorCode::kUnsupported, "%s: line %llu: field longer than 16 MiB", src_.name().c_str(), line_);
        }
        if (fields.size() > 100000) {
            raw_ = nullptr;
            return Error::make(ErrorCode::kUnsupported, "%s: line %llu: more than 100000 fields", src_.name().c_str(), line_);
        }
    }
}

int csv_column(const std::vector<std::string>& header, std::initializer_list<const char*> names) {
    for (const char* n : names)
        for (size_t i = 0; i < header.size(); ++i)
            if (header[i] == n) return static_cast<int>(i);
    return -1;
}

}  // namespace svla::tools::keysteps
