// The model image: what the writer writes, the loader reads back exactly; and the loader refuses
// every kind of damaged image with its own error (the table at the bottom: one row per kind).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <functional>
#include <set>
#include <string>
#include <vector>

#include "runtime/model_image.h"
#include "runtime/sha256.h"
#include "tests/support/test_paths.h"

namespace svla::runtime {
namespace {

TensorSpec spec_of(DType dtype, std::initializer_list<int64_t> dims, QuantScheme scheme = QuantScheme::kNone,
                   uint32_t group = 0) {
    TensorSpec s;
    s.dtype = dtype;
    s.scheme = scheme;
    s.group_size = group;
    for (int64_t d : dims) s.shape.dims[s.shape.n_dims++] = d;
    return s;
}

// A small image with every metadata type, a blob and tensors of four dtypes (one with scales).
ModelImageWriter sample_writer() {
    ModelImageWriter w;
    w.set_u32("arch.n_layers", 2);
    w.set_i32("test.neg", -5);
    w.set_i64("test.big", -(int64_t(1) << 40));
    w.set_u64("test.ubig", uint64_t(1) << 63);
    w.set_f32("norm.eps", 1e-5f);
    w.set_f64("test.pi", 3.141592653589793);
    w.set_bool("arch.tied_embeddings", true);
    w.set_string("rope.layout", "half_split");
    w.set_string("test.utf8", "caf\xc3\xa9");
    w.set_i32_array("test.ids", {1, -2, 3});
    w.set_f32_array("test.scales", {0.5f, 2.0f});
    w.set_string_array("test.words", {"a", "b\xc3\xa9", "", "<0x0A>"});
    std::vector<uint8_t> blob(100);
    for (size_t i = 0; i < blob.size(); i++) blob[i] = uint8_t(i);
    EXPECT_TRUE(w.add_blob("tokenizer.test", blob.data(), blob.size()).ok());

    std::vector<float> f(15);
    for (size_t i = 0; i < f.size(); i++) f[i] = float(i) - 7.5f;
    EXPECT_TRUE(w.add_f32("w.f32", {3, 5}, f.data()).ok());

    std::vector<int8_t> q(32);
    for (size_t i = 0; i < q.size(); i++) q[i] = int8_t(int(i) - 16);
    const float scales[4] = {1.0f, 0.5f, 0.25f, 2.0f};
    EXPECT_TRUE(w.add_tensor_copy("w.i8", spec_of(DType::kI8, {4, 8}, QuantScheme::kPerRowSymmetric), q.data(), 32, scales, 16).ok());

    std::vector<BlockQ8_0> blocks(4);
    for (int b = 0; b < 4; b++) {
        blocks[b].scale_f16 = f32_to_f16(0.125f * float(b + 1));
        for (int i = 0; i < 32; i++) blocks[b].q[i] = int8_t(i - b);
    }
    EXPECT_TRUE(w.add_tensor_copy("w.q8", spec_of(DType::kQ8_0, {2, 64}), blocks.data(), 4 * sizeof(BlockQ8_0)).ok());

    std::vector<uint16_t> bf(7);
    for (int i = 0; i < 7; i++) bf[i] = f32_to_bf16(float(i) * 0.75f);
    EXPECT_TRUE(w.add_tensor_copy("w.bf16", spec_of(DType::kBF16, {7}), bf.data(), 14).ok());
    return w;
}

std::vector<uint8_t> sample_bytes() {
    auto r = sample_writer().write_to_memory();
    EXPECT_TRUE(r.ok()) << r.message();
    return r.ok() ? std::move(r).value() : std::vector<uint8_t>();
}

TEST(ModelImage, RoundTripsMetadataBlobsAndTensors) {
    const std::vector<uint8_t> bytes = sample_bytes();
    auto img = ModelImage::from_memory(bytes.data(), bytes.size());
    ASSERT_TRUE(img.ok()) << img.message();
    EXPECT_EQ(*img->get_u32("arch.n_layers"), 2u);
    EXPECT_EQ(*img->get_i32("test.neg"), -5);
    EXPECT_EQ(*img->get_i64("test.big"), -(int64_t(1) << 40));
    EXPECT_EQ(*img->get_u64("test.ubig"), uint64_t(1) << 63);
    EXPECT_EQ(*img->get_f32("norm.eps"), 1e-5f);
    EXPECT_EQ(*img->get_f64("test.pi"), 3.141592653589793);
    EXPECT_TRUE(*img->get_bool("arch.tied_embeddings"));
    EXPECT_EQ(*img->get_string("rope.layout"), "half_split");
    EXPECT_EQ(*img->get_string("test.utf8"), "caf\xc3\xa9");
    auto ids = img->get_array("test.ids", MetaType::kI32);
    ASSERT_TRUE(ids.ok());
    ASSERT_EQ((*ids)->count, 3u);
    EXPECT_EQ((*ids)->i32_at(1), -2);
    auto sc = img->get_array("test.scales", MetaType::kF32);
    ASSERT_TRUE(sc.ok());
    EXPECT_EQ((*sc)->f32_at(1), 2.0f);
    auto words = img->get_array("test.words", MetaType::kString);
    ASSERT_TRUE(words.ok());
    EXPECT_EQ((*words)->strings(), (std::vector<std::string_view>{"a", "b\xc3\xa9", "", "<0x0A>"}));

    // Strict types and clear misses.
    EXPECT_EQ(img->get_i32("arch.n_layers").error().code(), ErrorCode::kCorrupt);
    EXPECT_NE(std::string(img->get_i32("arch.n_layers").message()).find("is u32, expected i32"), std::string::npos);
    EXPECT_EQ(img->get_u32("no.such").error().code(), ErrorCode::kNotFound);
    EXPECT_FALSE(img->get_array("test.ids", MetaType::kF32).ok());

    auto blob = img->blob("tokenizer.test");
    ASSERT_TRUE(blob.ok());
    ASSERT_EQ(blob->size, 100u);
    EXPECT_EQ(blob->data[42], 42);
    EXPECT_EQ(img->blob("nope").error().code(), ErrorCode::kNotFound);

    ASSERT_EQ(img->tensors().size(), 4u);
    EXPECT_EQ(img->tensors()[0].name, "w.f32");
    for (const TensorView& t : img->tensors()) {
        EXPECT_EQ((t.data - img->bytes()) % 64, 0) << t.name;
        if (t.aux) {
            EXPECT_EQ((t.aux - img->bytes()) % 64, 0) << t.name;
        }
    }
    auto f = img->tensor("w.f32");
    ASSERT_TRUE(f.ok());
    float row[64];
    dequantize_rows(**f, 2, 1, row);
    EXPECT_EQ(row[0], 10 - 7.5f);
    EXPECT_EQ(row[4], 14 - 7.5f);

    const TensorView* q = img->find_tensor("w.i8");
    ASSERT_NE(q, nullptr);
    EXPECT_EQ(q->spec.scheme, QuantScheme::kPerRowSymmetric);
    dequantize_rows(*q, 3, 1, row);
    EXPECT_EQ(row[0], float(24 - 16) * 2.0f);

    const TensorView* q8 = img->find_tensor("w.q8");
    ASSERT_NE(q8, nullptr);
    dequantize_rows(*q8, 1, 1, row);  // row 1 = blocks 2 and 3
    EXPECT_EQ(row[0], 0.375f * float(0 - 2));
    EXPECT_EQ(row[33], 0.5f * float(1 - 3));

    const TensorView* bf = img->find_tensor("w.bf16");
    ASSERT_NE(bf, nullptr);
    dequantize_rows(*bf, 0, 1, row);
    EXPECT_EQ(row[6], 4.5f);
    EXPECT_EQ(img->find_tensor("w.missing"), nullptr);
}

TEST(ModelImage, WritesTheSameBytesTwiceAndOpensFromAFile) {
    const std::vector<uint8_t> a = sample_bytes(), b = sample_bytes();
    EXPECT_EQ(a, b);
    const std::string path = testing::TempDir() + "/sample.svm";
    ASSERT_TRUE(sample_writer().write(path).ok());
    auto img = ModelImage::open(path);
    ASSERT_TRUE(img.ok()) << img.message();
    EXPECT_EQ(img->file_size(), a.size());
    EXPECT_EQ(0, std::memcmp(img->bytes(), a.data(), a.size()));
    // The data checksum in the header is the SHA-256 of the data section.
    uint8_t d[32];
    Sha256::digest(a.data() + img->data_offset(), img->data_size(), d);
    EXPECT_EQ(0, std::memcmp(d, img->data_sha256(), 32));
    ModelImage moved = std::move(img).value();
    EXPECT_EQ(*moved.get_string("rope.layout"), "half_split");  // views survive the move
    EXPECT_EQ(ModelImage::open(path + ".nope").error().code(), ErrorCode::kNotFound);
    std::remove(path.c_str());
}

TEST(ModelImageWriter, RefusesWhatItCannotRepresent) {
    ModelImageWriter w;
    std::vector<float> v(32);
    EXPECT_FALSE(w.add_f32("bad name", {4}, v.data()).ok());
    EXPECT_TRUE(w.add_f32("ok", {4}, v.data()).ok());
    EXPECT_FALSE(w.add_f32("ok", {4}, v.data()).ok()) << "duplicate";
    EXPECT_FALSE(w.add_f32("zero", {0}, v.data()).ok());
    EXPECT_FALSE(w.add_tensor_copy("short", spec_of(DType::kF32, {8}), v.data(), 16).ok());
    EXPECT_FALSE(w.add_tensor_copy("q", spec_of(DType::kQ8_0, {31}), v.data(), 34).ok());
    EXPECT_FALSE(w.add_tensor_copy("s", spec_of(DType::kF32, {4}, QuantScheme::kPerRowSymmetric), v.data(), 16).ok());
    EXPECT_FALSE(w.add_tensor_copy("g", spec_of(DType::kI8, {2, 6}, QuantScheme::kGroupSymmetric, 4), v.data(), 12).ok());
    EXPECT_FALSE(w.add_blob("", v.data(), 4).ok());
    w.set_u32("Bad.Key", 1);
    EXPECT_FALSE(w.write_to_memory().ok());
}

TEST(ModelImageWriter, GroupScalesAndFillFailuresReachTheCaller) {
    ModelImageWriter w;
    int8_t q[12] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
    float s[4] = {1, 2, 3, 4};  // 2 rows × 2 groups of 3
    ASSERT_TRUE(w.add_tensor_copy("g", spec_of(DType::kI8, {2, 6}, QuantScheme::kGroupSymmetric, 3), q, 12, s, 16).ok());
    auto bytes = w.write_to_memory();
    ASSERT_TRUE(bytes.ok());
    auto img = ModelImage::from_memory(bytes->data(), bytes->size());
    ASSERT_TRUE(img.ok()) << img.message();
    float out[12];
    dequantize_rows(img->tensors()[0], 0, 2, out);
    EXPECT_EQ(out[2], 3.0f);
    EXPECT_EQ(out[3], 8.0f);
    EXPECT_EQ(out[11], 48.0f);

    ModelImageWriter bad;
    ASSERT_TRUE(bad.add_tensor("t", spec_of(DType::kF32, {2}), [](uint8_t*, uint64_t) -> Status {
        return Error(ErrorCode::kIo, "source went away");
    }).ok());
    auto r = bad.write_to_memory();
    ASSERT_FALSE(r.ok());
    EXPECT_NE(std::string(r.message()).find("source went away"), std::string::npos);
}

// ---------------------------------------------------------------------------------------------------
// Damaged images.

template <class T>
void poke(std::vector<uint8_t>& b, uint64_t at, T v) {
    ASSERT_LE(at + sizeof v, b.size());
    std::memcpy(b.data() + at, &v, sizeof v);
}
template <class T>
T peek(const std::vector<uint8_t>& b, uint64_t at) {
    T v;
    std::memcpy(&v, b.data() + at, sizeof v);
    return v;
}

// Header field offsets (docs/model-image.md).
constexpr uint64_t kVersion = 8, kHeaderSize = 12, kMetaOffset = 24, kMetaSize = 32, kMetaCount = 40,
                   kBlobCount = 44, kBlobOffset = 48, kTensorCount = 64, kFlags = 68, kTensorOffset = 72, kTensorSize = 80,
                   kDataOffset = 88, kDataSize = 96;

// The byte after the name of the entry whose name (key) is `name`, in the section starting at the
// header field `section_field`: there the entry's fixed fields begin.
uint64_t after_name(const std::vector<uint8_t>& b, uint64_t section_field, const std::string& name) {
    const uint64_t begin = peek<uint64_t>(b, section_field);
    std::string needle(2, '\0');
    const uint16_t len = uint16_t(name.size());
    std::memcpy(&needle[0], &len, 2);
    needle += name;
    const std::string hay(b.begin(), b.end());
    const size_t at = hay.find(needle, begin);
    EXPECT_NE(at, std::string::npos) << name;
    return at + needle.size();
}
uint64_t meta_at(const std::vector<uint8_t>& b, const std::string& key) { return after_name(b, kMetaOffset, key); }
uint64_t blob_at(const std::vector<uint8_t>& b, const std::string& name) { return after_name(b, kBlobOffset, name); }
uint64_t tensor_at(const std::vector<uint8_t>& b, const std::string& name) { return after_name(b, kTensorOffset, name); }
// Tensor entry fields after the name.
constexpr uint64_t kTDtype = 0, kTScheme = 1, kTPacking = 2, kTDims = 3, kTGroup = 4, kTDim0 = 8, kTOffset = 40, kTSize = 48,
                   kTAuxOffset = 56, kTAuxSize = 64;

struct Damage {
    const char* what;
    std::function<void(std::vector<uint8_t>&)> mutate;
    const char* expected;  // a piece of the error message
};

// Residency::kHugePages reads the file into its own 2 MiB-aligned memory: the same bytes, the same
// validation (a damaged file is refused the same way), views that survive a move.
TEST(ModelImage, HugePageCopyHoldsTheSameBytesAndIsValidatedTheSame) {
    const std::vector<uint8_t> a = sample_bytes();
    const std::string path = testing::TempDir() + "/sample-huge.svm";
    ASSERT_TRUE(sample_writer().write(path).ok());
    OpenOptions o;
    o.residency = Residency::kHugePages;
    auto img = ModelImage::open(path, o);
    ASSERT_TRUE(img.ok()) << img.message();
    EXPECT_EQ(img->file_size(), a.size());
    EXPECT_EQ(0, std::memcmp(img->bytes(), a.data(), a.size()));
    EXPECT_EQ(reinterpret_cast<uintptr_t>(img->bytes()) % (2u << 20), 0u);
    ModelImage moved = std::move(img).value();
    EXPECT_EQ(*moved.get_string("rope.layout"), "half_split");
    std::vector<uint8_t> damaged = a;
    damaged.back() ^= 1;  // in the data section: the data checksum
    const std::string bad = testing::TempDir() + "/sample-huge-bad.svm";
    {
        std::FILE* f = std::fopen(bad.c_str(), "wb");
        ASSERT_NE(f, nullptr);
        ASSERT_EQ(std::fwrite(damaged.data(), 1, damaged.size(), f), damaged.size());
        std::fclose(f);
    }
    auto mapped_err = ModelImage::open(bad), huge_err = ModelImage::open(bad, o);
    ASSERT_FALSE(huge_err.ok());
    EXPECT_STREQ(huge_err.message(), mapped_err.message());
    EXPECT_EQ(*parse_residency("huge-pages"), Residency::kHugePages);
    EXPECT_EQ(*parse_residency("mapped"), Residency::kMapped);
    EXPECT_FALSE(parse_residency("ram").ok());
    std::remove(path.c_str());
    std::remove(bad.c_str());
}

TEST(ModelImage, RefusesEveryKindOfDamageWithItsOwnError) {
    const std::vector<Damage> cases = {
        {"cut to 100 bytes", [](auto& b) { b.resize(100); }, "shorter than the 192-byte header"},
        {"magic", [](auto& b) { b[0] = 'X'; }, "bad magic"},
        {"version", [](auto& b) { poke<uint32_t>(b, kVersion, 2); }, "format version 2"},
        {"header size", [](auto& b) { poke<uint32_t>(b, kHeaderSize, 128); }, "header size field is 128"},
        {"truncated by one byte", [](auto& b) { b.pop_back(); }, "truncated or appended to"},
        {"flags", [](auto& b) { poke<uint32_t>(b, kFlags, 1); }, "header flags 0x1"},
        {"reserved header byte", [](auto& b) { b[170] = 1; }, "reserved header byte 170"},
        {"absurd tensor count", [](auto& b) { poke<uint32_t>(b, kTensorCount, 1u << 30); }, "absurd entry counts"},
        {"metadata offset", [](auto& b) { poke<uint64_t>(b, kMetaOffset, 200); }, "metadata starts at byte 200"},
        {"metadata size past the file", [](auto& b) { poke<uint64_t>(b, kMetaSize, uint64_t(1) << 62); },
         "metadata of 4611686018427387904 bytes"},
        {"tensor table offset", [](auto& b) { poke<uint64_t>(b, kTensorOffset, peek<uint64_t>(b, kTensorOffset) + 8); },
         "tensor table starts at byte"},
        {"data offset unaligned", [](auto& b) { poke<uint64_t>(b, kDataOffset, peek<uint64_t>(b, kDataOffset) + 1); },
         "is not a multiple of 64"},
        {"data offset wrong", [](auto& b) { poke<uint64_t>(b, kDataOffset, peek<uint64_t>(b, kDataOffset) + 64); },
         "data section starts at byte"},
        {"data size", [](auto& b) { poke<uint64_t>(b, kDataSize, peek<uint64_t>(b, kDataSize) - 1); },
         "does not end at the end of the"},
        {"padding before data", [](auto& b) {
             const uint64_t tables_end = peek<uint64_t>(b, kTensorOffset) + peek<uint64_t>(b, kTensorSize);
             ASSERT_LT(tables_end, peek<uint64_t>(b, kDataOffset));
             b[tables_end] = 7;
         }, "padding byte"},
        {"one metadata entry too many", [](auto& b) { poke<uint32_t>(b, kMetaCount, peek<uint32_t>(b, kMetaCount) + 1); },
         "is cut off by the end of the section"},
        {"one metadata entry too few", [](auto& b) { poke<uint32_t>(b, kMetaCount, peek<uint32_t>(b, kMetaCount) - 1); },
         "metadata section has"},
        {"bad key characters", [](auto& b) { b[meta_at(b, "norm.eps") - 3] = 'E'; }, "is not 1..255 characters of [a-z0-9_.]"},
        {"unknown metadata type", [](auto& b) { b[meta_at(b, "norm.eps")] = 42; }, "unknown value type 42"},
        {"bool byte", [](auto& b) { b[meta_at(b, "arch.tied_embeddings") + 1] = 2; }, "bool byte is 2"},
        {"string length", [](auto& b) { poke<uint32_t>(b, meta_at(b, "rope.layout") + 1, 1u << 30); }, "string runs past the end"},
        {"invalid UTF-8", [](auto& b) { b[meta_at(b, "test.utf8") + 1 + 4 + 4] = 0xc3; b[meta_at(b, "test.utf8") + 1 + 4 + 3] = 0xff; },
         "not valid UTF-8"},
        {"array of arrays", [](auto& b) { b[meta_at(b, "test.ids") + 1] = uint8_t(MetaType::kArray); }, "array element type 8"},
        {"array count", [](auto& b) { poke<uint64_t>(b, meta_at(b, "test.ids") + 2, uint64_t(1) << 60); }, "cannot fit in the"},
        {"duplicate key", [](auto& b) { const uint64_t at = meta_at(b, "test.neg"); b[at - 2] = 'i'; b[at - 3] = 'b'; },
         "appears twice"},
        {"one blob entry too many", [](auto& b) { poke<uint32_t>(b, kBlobCount, 2); }, "cut off by the end of the blob table"},
        {"blob past the data", [](auto& b) { poke<uint64_t>(b, blob_at(b, "tokenizer.test") + 8, uint64_t(1) << 40); },
         "blob 'tokenizer.test': bytes"},
        {"blob unaligned", [](auto& b) { poke<uint64_t>(b, blob_at(b, "tokenizer.test"), 1); }, "blob 'tokenizer.test': offset 1"},
        {"one tensor entry too many", [](auto& b) { poke<uint32_t>(b, kTensorCount, peek<uint32_t>(b, kTensorCount) + 1); },
         "cut off by the end of the tensor table"},
        {"tensor table trailing bytes", [](auto& b) { poke<uint32_t>(b, kTensorCount, peek<uint32_t>(b, kTensorCount) - 1); },
         "tensor table has"},
        {"tensor name with a space", [](auto& b) { b[tensor_at(b, "w.f32") - 2] = ' '; }, "name is not 1..255 printable"},
        {"duplicate tensor", [](auto& b) { b[tensor_at(b, "w.q8") - 2] = 'i'; }, "tensor name 'w.i8' appears twice"},
        {"unknown dtype", [](auto& b) { b[tensor_at(b, "w.f32") + kTDtype] = 77; }, "unknown dtype code 77"},
        {"unknown scheme", [](auto& b) { b[tensor_at(b, "w.i8") + kTScheme] = 9; }, "unknown quantisation scheme code 9"},
        {"unknown packing", [](auto& b) { b[tensor_at(b, "w.i8") + kTPacking] = 5; }, "unknown packing code 5"},
        {"five dimensions", [](auto& b) { b[tensor_at(b, "w.f32") + kTDims] = 5; }, "5 dimensions (1 to 4 allowed)"},
        {"zero dimension", [](auto& b) { poke<uint64_t>(b, tensor_at(b, "w.f32") + kTDim0, 0); }, "dimension 0 is 0"},
        {"absurd dimension", [](auto& b) { poke<uint64_t>(b, tensor_at(b, "w.f32") + kTDim0, uint64_t(1) << 40); },
         "absurdly large"},
        {"absurd element count", [](auto& b) {
             poke<uint64_t>(b, tensor_at(b, "w.f32") + kTDim0, (uint64_t(1) << 31) - 1);
             poke<uint64_t>(b, tensor_at(b, "w.f32") + kTDim0 + 8, (uint64_t(1) << 31) - 1);
         }, "more than 2^40 elements"},
        {"unused dimension set", [](auto& b) { poke<uint64_t>(b, tensor_at(b, "w.f32") + kTDim0 + 16, 3); }, "unused dimension 2"},
        {"scheme on f32", [](auto& b) { b[tensor_at(b, "w.f32") + kTScheme] = 1; }, "needs dtype i8, not f32"},
        {"group size without groups", [](auto& b) { poke<uint32_t>(b, tensor_at(b, "w.i8") + kTGroup, 4); },
         "group size 4 given for scheme per_row_symmetric"},
        {"q8_0 not in blocks of 32", [](auto& b) { poke<uint64_t>(b, tensor_at(b, "w.q8") + kTDim0 + 8, 48); },
         "multiple of 32"},
        {"dtype changed", [](auto& b) { b[tensor_at(b, "w.f32") + kTDtype] = uint8_t(DType::kF16); }, "data bytes, but f16"},
        {"data size", [](auto& b) { poke<uint64_t>(b, tensor_at(b, "w.f32") + kTSize, 64); }, "64 data bytes, but f32"},
        {"aux size", [](auto& b) { poke<uint64_t>(b, tensor_at(b, "w.i8") + kTAuxSize, 8); }, "8 auxiliary bytes, but scheme"},
        {"aux offset without aux", [](auto& b) { poke<uint64_t>(b, tensor_at(b, "w.f32") + kTAuxOffset, 64); },
         "auxiliary offset 64 given without"},
        {"tensor past the data", [](auto& b) { poke<uint64_t>(b, tensor_at(b, "w.bf16") + kTOffset, (peek<uint64_t>(b, kDataSize) / 64 + 1) * 64); },
         "tensor 'w.bf16': bytes"},
        {"tensor unaligned", [](auto& b) { poke<uint64_t>(b, tensor_at(b, "w.f32") + kTOffset, peek<uint64_t>(b, tensor_at(b, "w.f32") + kTOffset) + 4); },
         "tensor 'w.f32': offset"},
        {"aux past the data", [](auto& b) { poke<uint64_t>(b, tensor_at(b, "w.i8") + kTAuxOffset, uint64_t(1) << 20); },
         "auxiliary data of tensor 'w.i8': bytes"},
        {"tensors overlap", [](auto& b) { poke<uint64_t>(b, tensor_at(b, "w.bf16") + kTOffset, peek<uint64_t>(b, tensor_at(b, "w.f32") + kTOffset)); },
         "overlaps tensor 'w.f32'"},
        {"tensor overlaps a blob", [](auto& b) { poke<uint64_t>(b, tensor_at(b, "w.bf16") + kTOffset, 0); }, "overlaps blob 'tokenizer.test'"},
        {"metadata value flipped", [](auto& b) { b[meta_at(b, "norm.eps") + 2] ^= 0x10; }, "index checksum mismatch"},
        {"weight flipped", [](auto& b) { b.back() ^= 1; }, "data checksum mismatch"},
    };
    const std::vector<uint8_t> good = sample_bytes();
    ASSERT_TRUE(ModelImage::from_memory(good.data(), good.size()).ok());
    std::set<std::string> messages;
    for (const Damage& d : cases) {
        std::vector<uint8_t> bad = good;
        d.mutate(bad);
        auto r = ModelImage::from_memory(bad.data(), bad.size());
        ASSERT_FALSE(r.ok()) << d.what << ": accepted";
        const std::string msg = r.message();
        EXPECT_NE(msg.find(d.expected), std::string::npos) << d.what << ": got \"" << msg << "\"";
        EXPECT_TRUE(r.error().code() == ErrorCode::kCorrupt || r.error().code() == ErrorCode::kUnsupported) << d.what;
        EXPECT_TRUE(messages.insert(msg).second) << d.what << ": same message as another case: " << msg;
    }
    EXPECT_GE(messages.size(), 20u);
    std::printf("%zu kinds of damage refused with distinct errors\n", messages.size());
}

TEST(ModelImage, EveryTruncationIsRefused) {
    const std::vector<uint8_t> good = sample_bytes();
    for (size_t n = 0; n < good.size(); n++) {
        std::vector<uint8_t> cut(good.begin(), good.begin() + static_cast<long>(n));
        ASSERT_FALSE(ModelImage::from_memory(cut.data(), cut.size()).ok()) << n;
    }
}

TEST(ModelImage, ChecksumsCanBeSkippedButStructureCannot) {
    std::vector<uint8_t> b = sample_bytes();
    b.back() ^= 1;
    OpenOptions lax;
    lax.verify_checksums = false;
    EXPECT_TRUE(ModelImage::from_memory(b.data(), b.size(), lax).ok());
    b[0] = 'X';
    EXPECT_FALSE(ModelImage::from_memory(b.data(), b.size(), lax).ok());
}

// The seed corpus of tests/fuzz/model_image_fuzz.cpp: small valid images of every section kind.
// The committed files must be exactly what the writer makes now; SVLA_WRITE_FUZZ_SEEDS=1 rewrites them
// (after a format change).
std::vector<std::pair<std::string, ModelImageWriter>> fuzz_seeds() {
    std::vector<std::pair<std::string, ModelImageWriter>> seeds;
    seeds.emplace_back("empty.svm", ModelImageWriter());
    ModelImageWriter m;
    m.set_u32("arch.n_layers", 2);
    m.set_i32("vocab.bos_id", 1);
    m.set_i64("test.i64", -3);
    m.set_u64("test.u64", 7);
    m.set_f32("norm.eps", 1e-5f);
    m.set_f64("test.f64", 0.25);
    m.set_bool("arch.tied_embeddings", false);
    m.set_string("rope.layout", "interleaved");
    m.set_i32_array("test.ids", {1, 2, 3});
    m.set_f32_array("test.f", {0.5f});
    m.set_string_array("test.s", {"a", "\xc3\xa9", ""});
    seeds.emplace_back("metadata.svm", std::move(m));
    ModelImageWriter t;
    std::vector<uint8_t> blob(40, 9);
    EXPECT_TRUE(t.add_blob("tokenizer.llama2c", blob.data(), blob.size()).ok());
    std::vector<float> f(12, 1.5f);
    EXPECT_TRUE(t.add_f32("model.norm.weight", {12}, f.data()).ok());
    EXPECT_TRUE(t.add_f32("model.embed_tokens.weight", {3, 4}, f.data()).ok());
    const int8_t q[8] = {1, -1, 2, -2, 3, -3, 4, -4};
    const float row_scales[2] = {0.5f, 2.0f}, group_scales[4] = {1, 2, 3, 4};
    EXPECT_TRUE(t.add_tensor_copy("w.i8", spec_of(DType::kI8, {2, 4}, QuantScheme::kPerRowSymmetric), q, 8, row_scales, 8).ok());
    EXPECT_TRUE(t.add_tensor_copy("w.g8", spec_of(DType::kI8, {2, 4}, QuantScheme::kGroupSymmetric, 2), q, 8, group_scales, 16).ok());
    std::vector<uint8_t> block(34, 3);
    EXPECT_TRUE(t.add_tensor_copy("w.q8", spec_of(DType::kQ8_0, {32}), block.data(), 34).ok());
    const uint16_t halves[6] = {0x3c00, 0, 0x7c00, 0x8001, 0x3555, 0xfbff};
    EXPECT_TRUE(t.add_tensor_copy("w.f16", spec_of(DType::kF16, {1, 2, 3}), halves, 12).ok());
    EXPECT_TRUE(t.add_tensor_copy("w.bf16", spec_of(DType::kBF16, {1, 2, 3, 1}), halves, 12).ok());
    const int32_t ints[6] = {1, 2, 3, 4, 5, 6};
    EXPECT_TRUE(t.add_tensor_copy("w.i32", spec_of(DType::kI32, {1, 2, 3}), ints, 24).ok());
    t.set_string("general.architecture", "test");
    seeds.emplace_back("tensors.svm", std::move(t));
    return seeds;
}

TEST(ModelImage, FuzzSeedsAreWhatTheWriterWrites) {
    const std::string dir = test::repo_root() + "/tests/fuzz/corpus/model_image";
    const bool rewrite = std::getenv("SVLA_WRITE_FUZZ_SEEDS") != nullptr;
    const auto files = static_cast<size_t>(
        std::distance(std::filesystem::directory_iterator(dir), std::filesystem::directory_iterator()));
    for (auto& [name, writer] : fuzz_seeds()) {
        auto bytes = writer.write_to_memory();
        ASSERT_TRUE(bytes.ok()) << name;
        ASSERT_TRUE(ModelImage::from_memory(bytes->data(), bytes->size()).ok()) << name;
        const std::string path = dir + "/" + name;
        if (rewrite) {
            ASSERT_TRUE(writer.write(path).ok());
        }
        std::ifstream in(path, std::ios::binary);
        const std::vector<uint8_t> committed((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        EXPECT_EQ(committed, *bytes) << name << " differs from what the writer makes; rerun with SVLA_WRITE_FUZZ_SEEDS=1";
    }
    EXPECT_EQ(files, fuzz_seeds().size()) << "every file in " << dir << " is a seed made here";
}

TEST(Tensor, HalfFloatConversionsAreExact) {
    // Every f16 survives f16 → f32 → f16 (NaNs stay NaN).
    for (uint32_t h = 0; h < 0x10000; h++) {
        const float f = f16_to_f32(uint16_t(h));
        if (std::isnan(f)) {
            EXPECT_TRUE(std::isnan(f16_to_f32(f32_to_f16(f))));
            continue;
        }
        ASSERT_EQ(f32_to_f16(f), h) << std::hex << h;
    }
    EXPECT_EQ(f16_to_f32(0x3c00), 1.0f);
    EXPECT_EQ(f16_to_f32(0x0001), std::ldexp(1.0f, -24));
    EXPECT_EQ(f32_to_f16(65520.0f), 0x7c00);       // rounds to infinity
    EXPECT_EQ(f32_to_f16(65519.0f), 0x7bff);
    EXPECT_EQ(f32_to_f16(std::ldexp(1.0f, -25)), 0);  // a tie, to even (zero)
    EXPECT_EQ(f32_to_f16(std::ldexp(1.5f, -25)), 1);
    EXPECT_EQ(f32_to_f16(1.0f + std::ldexp(1.0f, -11)), 0x3c00);  // tie to even
    EXPECT_EQ(f32_to_f16(1.0f + 3 * std::ldexp(1.0f, -11)), 0x3c02);
    EXPECT_EQ(bf16_to_f32(0x3f80), 1.0f);
    EXPECT_EQ(f32_to_bf16(1.0f + std::ldexp(1.0f, -8)), 0x3f80);  // tie to even
    EXPECT_EQ(f32_to_bf16(1.0f + 3 * std::ldexp(1.0f, -8)), 0x3f82);
}

}  // namespace
}  // namespace svla::runtime
