// svla-keysteps — RLDS / TFDS episodes stored as TFRecord files of tf.train.Example protobufs.
//
// TFRecord framing (tensorflow/core/lib/io/record_writer.cc): per record
//   uint64 length (LE) | uint32 masked CRC-32C of those 8 bytes | data[length] | uint32 masked CRC-32C of data
// with mask(crc) = ((crc >> 15) | (crc << 17)) + 0xa282ead8. Both CRCs are checked.
//
// tf.train.Example (tensorflow/core/example/{example,feature}.proto), the only fields read:
//   Example  { Features features = 1; }
//   Features { map<string, Feature> feature = 1; }   // entries: { string key = 1; Feature value = 2; }
//   Feature  { oneof kind { BytesList bytes_list = 1; FloatList float_list = 2; Int64List int64_list = 3; } }
//   BytesList { repeated bytes value = 1; }  FloatList { repeated float value = 1 [packed]; }
//   Int64List { repeated int64 value = 1 [packed]; }   (packed and unpacked encodings both accepted)
// RLDS flattens the steps: steps/action holds T x D floats, steps/is_first T ints, and so on.
#include <cstring>

#include "tools/keysteps/episode.h"

namespace svla::tools::keysteps {

// CRC-32C, reflected polynomial 0x82F63B78, table driven (slicing by one byte is enough here: the
// reader is bounded by protobuf parsing, not by the CRC).
uint32_t crc32c(const void* data, size_t n, uint32_t crc) {
    static const auto table = [] {
        std::array<uint32_t, 256> t{};
        for (uint32_t i = 0; i < 256; ++i) {
            uint32_t c = i;
            for (int k = 0; k < 8; ++k) c = (c & 1) ? (c >> 1) ^ 0x82F63B78u : c >> 1;
            t[i] = c;
        }
        return t;
    }();
    const auto* p = static_cast<const uint8_t*>(data);
    crc = ~crc;
    for (size_t i = 0; i < n; ++i) crc = table[(crc ^ p[i]) & 0xFF] ^ (crc >> 8);
    return ~crc;
}

namespace {

// A protobuf wire-format cursor over one buffer.
struct Wire {
    const uint8_t* p;
    const uint8_t* end;

    bool done() const { return p >= end; }
    bool varint(uint64_t& v) {
        v = 0;
        for (int shift = 0; shift < 64; shift += 7) {
            if (p >= end) return false;
            uint8_t b = *p++;
            v |= static_cast<uint64_t>(b & 0x7F) << shift;
            if (!(b & 0x80)) return true;
        }
        return false;  // more than 10 bytes
    }
    bool bytes(const uint8_t*& b, size_t& n) {
        uint64_t len;
        if (!varint(len) || len > static_cast<uint64_t>(end - p)) return false;
        b = p;
        n = static_cast<size_t>(len);
        p += len;
        return true;
    }
    // Skips a field of the given wire type; false on malformed or group encodings.
    bool skip(uint32_t wire_type) {
        uint64_t v;
        const uint8_t* b;
        size_t n;
        switch (wire_type) {
            case 0: return varint(v);
            case 1: if (end - p < 8) return false; p += 8; return true;
            case 2: return bytes(b, n);
            case 5: if (end - p < 4) return false; p += 4; return true;
            default: return false;
        }
    }
};

struct FeatureRef {
    int kind = 0;  // 1 bytes, 2 float, 3 int64
    const uint8_t* data = nullptr;
    size_t size = 0;
};

// Walks the fields of one message: fn(field, wire_type, wire) reads the value of a field it wants
// and returns kTaken, or returns kSkip to have it skipped, or kBad. False on any malformed encoding.
enum FieldResult { kTaken, kSkip, kBad };
template <class F>
bool each_field(const uint8_t* data, size_t size, F&& fn) {
    Wire w{data, data + size};
    while (!w.done()) {
        uint64_t tag;
        if (!w.varint(tag)) return false;
        const uint32_t field = static_cast<uint32_t>(tag >> 3), type = static_cast<uint32_t>(tag & 7);
        const FieldResult r = fn(field, type, w);
        if (r == kBad || (r == kSkip && !w.skip(type))) return false;
    }
    return true;
}

// The values of a FloatList / Int64List / BytesList message (field 1, packed or not).
template <class F>
bool each_float(const FeatureRef& f, F&& fn) {
    return each_field(f.data, f.size, [&](uint32_t field, uint32_t type, Wire& w) {
        if (field != 1 || (type != 2 && type != 5)) return kSkip;
        const uint8_t* b = w.p;
        size_t n = 4;
        if (type == 2 ? !w.bytes(b, n) || n % 4 : w.end - w.p < 4) return kBad;
        if (type == 5) w.p += 4;
        for (size_t i = 0; i < n; i += 4) {
            float v;
            std::memcpy(&v, b + i, 4);
            fn(v);
        }
        return kTaken;
    });
}

template <class F>
bool each_int64(const FeatureRef& f, F&& fn) {
    return each_field(f.data, f.size, [&](uint32_t field, uint32_t type, Wire& w) {
        if (field != 1 || (type != 2 && type != 0)) return kSkip;
        uint64_t v;
        if (type == 0) {
            if (!w.varint(v)) return kBad;
            fn(static_cast<int64_t>(v));
            return kTaken;
        }
        const uint8_t* b;
        size_t n;
        if (!w.bytes(b, n)) return kBad;
        for (Wire packed{b, b + n}; !packed.done();) {
            if (!packed.varint(v)) return kBad;
            fn(static_cast<int64_t>(v));
        }
        return kTaken;
    });
}

template <class F>
bool each_bytes(const FeatureRef& f, F&& fn) {
    return each_field(f.data, f.size, [&](uint32_t field, uint32_t type, Wire& w) {
        if (field != 1 || type != 2) return kSkip;
        const uint8_t* b;
        size_t n;
        if (!w.bytes(b, n)) return kBad;
        fn(b, n);
        return kTaken;
    });
}

// The features of one Example we care about, as views into the record buffer.
struct ExampleFeatures {
    FeatureRef action, is_first, instruction, image, reward, episode_id, file_path;
};

// Example.features (1) -> Features.feature (1, map entries) -> {key (1), Feature (2)} -> kind (1..3).
bool parse_example(const uint8_t* data, size_t size, const std::string& image_key, ExampleFeatures& ex) {
    auto feature_value = [](const uint8_t* b, size_t n, FeatureRef& out) {
        return each_field(b, n, [&](uint32_t field, uint32_t type, Wire& w) {
            if (field < 1 || field > 3 || type != 2) return kSkip;
            out.kind = static_cast<int>(field);
            return w.bytes(out.data, out.size) ? kTaken : kBad;
        });
    };
    auto map_entry = [&](const uint8_t* b, size_t n) {
        std::string_view key;
        FeatureRef value;
        bool ok = each_field(b, n, [&](uint32_t field, uint32_t type, Wire& w) {
            if (type != 2 || (field != 1 && field != 2)) return kSkip;
            const uint8_t* vb;
            size_t vn;
            if (!w.bytes(vb, vn)) return kBad;
            if (field == 1) key = std::string_view(reinterpret_cast<const char*>(vb), vn);
            else if (!feature_value(vb, vn, value)) return kBad;
            return kTaken;
        });
        if (!ok) return false;
        if (key == "steps/action") ex.action = value;
        else if (key == "steps/is_first") ex.is_first = value;
        else if (key == "steps/language_instruction") ex.instruction = value;
        else if (key == "steps/reward") ex.reward = value;
        else if (key == "episode_metadata/episode_id") ex.episode_id = value;
        else if (key == "episode_metadata/file_path") ex.file_path = value;
        if (key == image_key) ex.image = value;
        return true;
    };
    // Both Example and Features keep what we want in field 1.
    auto field_one = [](auto&& inner) {
        return [inner](uint32_t field, uint32_t type, Wire& w) {
            if (field != 1 || type != 2) return kSkip;
            const uint8_t* b;
            size_t n;
            if (!w.bytes(b, n)) return kBad;
            return inner(b, n) ? kTaken : kBad;
        };
    };
    return each_field(data, size, field_one([&](const uint8_t* fb, size_t fn) {
        return each_field(fb, fn, field_one(map_entry));
    }));
}

uint32_t le32(const uint8_t* p) { uint32_t v; std::memcpy(&v, p, 4); return v; }
uint64_t le64(const uint8_t* p) { uint64_t v; std::memcpy(&v, p, 8); return v; }

}  // namespace

Status read_tfrecord_episodes(const ByteSource& src, const ReadOptions& options, const EpisodeSink& sink) {
    const uint64_t size = src.size();
    uint64_t offset = 0;
    int64_t index = 0;
    std::vector<uint8_t> record;
    Episode ep;
    while (offset < size) {
        if (options.limit >= 0 && index >= options.limit) break;
        uint8_t head[12];
        if (size - offset < 12)
            return Error::make(ErrorCode::kCorrupt, "%s: record %lld at byte %llu: truncated header (%llu bytes left)",
                               src.name().c_str(), static_cast<long long>(index), static_cast<unsigned long long>(offset),
                               static_cast<unsigned long long>(size - offset));
        SVLA_TRY(src.read_at(offset, head, 12));
        if (tfrecord_mask_crc(crc32c(head, 8)) != le32(head + 8))
            return Error::make(ErrorCode::kCorrupt, "%s: record %lld at byte %llu: length CRC-32C mismatch",
                               src.name().c_str(), static_cast<long long>(index), static_cast<unsigned long long>(offset));
        const uint64_t len = le64(head);
        if (len > options.max_record_bytes || len > size - offset - 12 || size - offset - 12 - len < 4)
            return Error::make(ErrorCode::kCorrupt, "%s: record %lld at byte %llu: length %llu passes the end of the file",
                               src.name().c_str(), static_cast<long long>(index), static_cast<unsigned long long>(offset),
                               static_cast<unsigned long long>(len));
        record.resize(static_cast<size_t>(len) + 4);
        SVLA_TRY(src.read_at(offset + 12, record.data(), record.size()));
        if (tfrecord_mask_crc(crc32c(record.data(), static_cast<size_t>(len))) != le32(record.data() + len))
            return Error::make(ErrorCode::kCorrupt, "%s: record %lld at byte %llu: data CRC-32C mismatch",
                               src.name().c_str(), static_cast<long long>(index), static_cast<unsigned long long>(offset));
        const std::string where = src.name() + ": record " + std::to_string(index);
        ExampleFeatures ex;
        if (!parse_example(record.data(), static_cast<size_t>(len), options.image_feature, ex))
            return Error::make(ErrorCode::kCorrupt, "%s: not a valid tf.train.Example", where.c_str());
        if (ex.action.kind != 2) return Error::make(ErrorCode::kCorrupt, "%s: no float feature 'steps/action'", where.c_str());

        ep.clear();
        ep.index = index;
        bool ok = each_float(ex.action, [&](float v) { ep.action.push_back(static_cast<double>(v)); });
        if (!ok) return Error::make(ErrorCode::kCorrupt, "%s: malformed 'steps/action'", where.c_str());
        // T from steps/is_first (one per step), else the instructions, else the rewards.
        int64_t steps = -1;
        auto count_values = [&](const FeatureRef& f) -> int64_t {
            int64_t n = 0;
            bool good = f.kind == 3 ? each_int64(f, [&](int64_t) { ++n; })
                        : f.kind == 2 ? each_float(f, [&](float) { ++n; })
                        : f.kind == 1 ? each_bytes(f, [&](const uint8_t*, size_t) { ++n; }) : false;
            return good ? n : -1;
        };
        if (ex.is_first.kind) steps = count_values(ex.is_first);
        else if (ex.instruction.kind) steps = count_values(ex.instruction);
        else if (ex.reward.kind) steps = count_values(ex.reward);
        if (steps < 0)
            return Error::make(ErrorCode::kCorrupt, "%s: cannot tell the number of steps (no steps/is_first, "
                               "steps/language_instruction or steps/reward)", where.c_str());
        if (static_cast<uint64_t>(steps) > options.max_steps)
            return Error::make(ErrorCode::kUnsupported, "%s: %lld steps (limit %llu)", where.c_str(),
                               static_cast<long long>(steps), static_cast<unsigned long long>(options.max_steps));
        if (steps == 0 ? !ep.action.empty() : ep.action.size() % static_cast<size_t>(steps) != 0)
            return Error::make(ErrorCode::kCorrupt, "%s: %zu action values do not split into %lld steps", where.c_str(),
                               ep.action.size(), static_cast<long long>(steps));
        ep.steps = static_cast<int>(steps);
        ep.dims = steps ? static_cast<int>(ep.action.size() / static_cast<size_t>(steps)) : 0;
        if (ex.instruction.kind == 1) {
            bool first = true;
            each_bytes(ex.instruction, [&](const uint8_t* b, size_t n) {
                if (first) ep.instruction.assign(reinterpret_cast<const char*>(b), n);
                first = false;
            });
        }
        if (ex.episode_id.kind == 3) each_int64(ex.episode_id, [&](int64_t v) { ep.source_id = std::to_string(v); });
        else if (ex.file_path.kind == 1)
            each_bytes(ex.file_path, [&](const uint8_t* b, size_t n) { ep.source_id.assign(reinterpret_cast<const char*>(b), n); });
        if (options.load_image_bytes && ex.image.kind == 1) {
            each_bytes(ex.image, [&](const uint8_t* b, size_t n) { ep.image_jpeg.emplace_back(reinterpret_cast<const char*>(b), n); });
            if (ep.image_jpeg.size() != static_cast<size_t>(ep.steps))
                return Error::make(ErrorCode::kCorrupt, "%s: %zu images for %d steps", where.c_str(), ep.image_jpeg.size(), ep.steps);
        }
        SVLA_TRY(check_episode_shape(ep, options, where));
        SVLA_TRY(sink(ep));
        offset += 12 + len + 4;
        ++index;
    }
    return Status();
}

}  // namespace svla::tools::keysteps
