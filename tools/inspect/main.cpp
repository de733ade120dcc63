// svla-inspect — what a model image holds: header, metadata, blobs, tensor table, and the decoder's
// memory plan for a context length. See docs/cli.md.
#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "runtime/arena.h"
#include "runtime/decoder.h"
#include "runtime/model_image.h"
#include "runtime/sha256.h"
#include "kernels/base/args.h"

using namespace svla;
using namespace svla::runtime;

namespace {

void usage() {
    std::fprintf(stderr,
                 "usage: svla-inspect FILE.svm [--context N] [--batch N] [--workers N] [--no-tensors] [--no-verify]\n"
                 "  --context N   memory plan for N positions (default: the model's arch.max_seq_len)\n"
                 "  --no-verify   skip the SHA-256 checks (show a damaged file's tables)\n");
}

// One metadata value, arrays shortened to their first elements.
std::string value_text(const MetaEntry& e) {
    auto scalar = [](MetaType t, const uint8_t* p) -> std::string {
        char buf[64];
        switch (t) {
            case MetaType::kI32: { int32_t v; std::memcpy(&v, p, 4); std::snprintf(buf, sizeof buf, "%" PRId32, v); break; }
            case MetaType::kI64: { int64_t v; std::memcpy(&v, p, 8); std::snprintf(buf, sizeof buf, "%" PRId64, v); break; }
            case MetaType::kU32: { uint32_t v; std::memcpy(&v, p, 4); std::snprintf(buf, sizeof buf, "%" PRIu32, v); break; }
            case MetaType::kU64: { uint64_t v; std::memcpy(&v, p, 8); std::snprintf(buf, sizeof buf, "%" PRIu64, v); break; }
            case MetaType::kF32: { float v; std::memcpy(&v, p, 4); std::snprintf(buf, sizeof buf, "%.9g", static_cast<double>(v)); break; }
            case MetaType::kF64: { double v; std::memcpy(&v, p, 8); std::snprintf(buf, sizeof buf, "%.17g", v); break; }
            case MetaType::kBool: return *p ? "true" : "false";
            default: return "?";
        }
        return buf;
    };
    auto quoted = [](std::string_view s) {
        std::string out = "\"";
        for (char c : s.substr(0, 80)) {
            if (c == '\n') out += "\\n";
            else if (c == '"') out += "\\\"";
            else out += c;
        }
        return out + (s.size() > 80 ? "…\"" : "\"");
    };
    if (e.type == MetaType::kString) return quoted(std::string_view(reinterpret_cast<const char*>(e.payload), e.payload_size));
    if (e.type != MetaType::kArray) return scalar(e.type, e.payload);
    std::string out = "[" + std::to_string(e.count) + " × " + meta_type_name(e.element_type) + "] ";
    const uint64_t shown = e.count < 8 ? e.count : 8;
    if (e.element_type == MetaType::kString) {
        const auto strings = e.strings();
        for (uint64_t i = 0; i < shown; i++) out += (i ? ", " : "") + quoted(strings[i]);
    } else {
        const uint64_t size = e.element_type == MetaType::kBool ? 1 : (e.element_type == MetaType::kI64 || e.element_type == MetaType::kU64 ||
                                                                       e.element_type == MetaType::kF64) ? 8 : 4;
        for (uint64_t i = 0; i < shown; i++) out += (i ? ", " : "") + scalar(e.element_type, e.payload + i * size);
    }
    return out + (e.count > shown ? ", …" : "");
}

}  // namespace

int main(int argc, char** argv) {
    std::string path;
    DecoderOptions opts;
    bool tensors = true;
    OpenOptions open_opts;
    svla::Args a(argc, argv);
    while (a.more()) {
        if (a.flag("help") || std::strcmp(a.peek(), "-h") == 0) {
            usage();
            return 0;
        }
        else if (a.option("context", &opts.max_context)) {}
        else if (a.option("batch", &opts.max_batch)) {}
        else if (a.option("workers", &opts.parallel.workers)) {}
        else if (a.flag("no-tensors")) tensors = false;
        else if (a.flag("no-verify")) open_opts.verify_checksums = false;
        else if (path.empty() && a.peek()[0] != '-') path = a.next();
        else (void)a.unexpected();  // recorded: a.ok() is false now
        if (!a.ok()) {
            std::fprintf(stderr, "svla-inspect: %s\n", a.status().message());
            usage();
            return 2;
        }
    }
    if (path.empty()) {
        usage();
        return 2;
    }
    auto img = ModelImage::open(path, open_opts);
    if (!img.ok()) {
        std::fprintf(stderr, "svla-inspect: %s\n", img.message());
        return 1;
    }
    char index_hex[65], data_hex[65];
    sha256_hex(img->index_sha256(), index_hex);
    sha256_hex(img->data_sha256(), data_hex);
    char verified[96] = ", checksums NOT verified";
    if (open_opts.verify_checksums) {
        const double s = img->verify_seconds();
        std::snprintf(verified, sizeof verified, ", checksums verified in %.3f s (%.2f GB/s)", s,
                      s > 0 ? static_cast<double>(img->file_size()) / s * 1e-9 : 0.0);
    }
    std::printf("%s: svla model image v%u, %s (%" PRIu64 " bytes)%s\n", path.c_str(), kImageVersion, format_bytes(img->file_size()).c_str(),
                img->file_size(), verified);
    std::printf("  data    %s at byte %" PRIu64 ", sha256 %s\n", format_bytes(img->data_size()).c_str(), img->data_offset(), data_hex);
    std::printf("  index   sha256 %s\n", index_hex);

    std::printf("\nmetadata (%zu):\n", img->metadata().size());
    for (const MetaEntry& e : img->metadata())
        std::printf("  %-28.*s %-7s %s\n", static_cast<int>(e.key.size()), e.key.data(),
                    e.type == MetaType::kArray ? "array" : meta_type_name(e.type), value_text(e).c_str());

    std::printf("\nblobs (%zu):\n", img->blobs().size());
    for (const BlobView& b : img->blobs())
        std::printf("  %-40.*s %12" PRIu64 " bytes\n", static_cast<int>(b.name.size()), b.name.data(), b.size);

    std::printf("\ntensors (%zu, %s):\n", img->tensors().size(), format_bytes(img->tensor_bytes()).c_str());
    if (tensors) {
        for (const TensorView& t : img->tensors()) {
            std::string shape = "[";
            for (int d = 0; d < t.spec.shape.n_dims; d++) shape += (d ? ", " : "") + std::to_string(t.spec.shape.dims[d]);
            shape += "]";
            std::string scheme;
            if (t.spec.scheme != QuantScheme::kNone) scheme = std::string(" ") + scheme_name(t.spec.scheme);
            if (t.spec.group_size) scheme += " g" + std::to_string(t.spec.group_size);
            if (t.spec.packing != Packing::kRowMajor) scheme += std::string(" ") + packing_name(t.spec.packing);
            std::printf("  %-48.*s %-5s %-18s %12" PRIu64 " @ %-12" PRIu64 "%s\n", static_cast<int>(t.name.size()), t.name.data(),
                        dtype_name(t.spec.dtype), shape.c_str(), t.size, static_cast<uint64_t>(t.data - img->bytes()), scheme.c_str());
        }
    }

    if (img->has("general.architecture")) {
        std::printf("\n");
        auto plan = Decoder::plan(*img, opts);
        if (!plan.ok()) {
            std::printf("no decoder plan: %s\n", plan.message());
            return 0;
        }
        std::fputs(plan->describe().c_str(), stdout);
    }
    return 0;
}
