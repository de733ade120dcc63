// svla-keysteps — an RFC 4180 record reader (quoted fields may hold commas, quotes and newlines),
// streaming over a ByteSource. Used for the CSV episode form and for reading keystep CSVs back.
#pragma once

#include <algorithm>
#include <string>
#include <vector>

#include "tools/keysteps/episode.h"

namespace svla::tools::keysteps {

class CsvReader {
public:
    explicit CsvReader(const ByteSource& src)
        : src_(src), buf_(static_cast<size_t>(std::min<uint64_t>(1 << 16, src.size() + 1))) {}

    // Reads the next record into `fields` (and its exact bytes, line end included, into `raw` when
    // given); false at the end of input.
    Result<bool> next(std::vector<std::string>& fields, std::string* raw = nullptr);
    // The line on which the last record started (1-based).
    unsigned long long line() const { return record_line_; }
    const std::string& name() const { return src_.name(); }

private:
    int fill();
    int get();
    int peek();

    const ByteSource& src_;
    std::vector<char> buf_;
    size_t pos_ = 0, len_ = 0;
    uint64_t offset_ = 0;
    unsigned long long line_ = 0, record_line_ = 0;
    std::string* raw_ = nullptr;
    Status status_;
};

// Index of the first header name that exists, or -1.
int csv_column(const std::vector<std::string>& header, std::initializer_list<const char*> names);

}  // namespace svla::tools::keysteps
