// svla-plan — planner mode from files: what the world model foresees after the current frame, drawn.
//
//   svla-plan --model M.svm --instruction TEXT --front F.jpg [--history DIR] --frames N [--greedy | --seed S]
//             -o DIR [--vq V.svm] [--truth T.jpg] [--size WxH] [--threads N] [--top-k K] [--temperature X]
//             [--context-header-frames T] [--null-header-frames T] [--out-prompt FILE.i32]
//
// The context is the JPEG frames of --history (sorted by name, oldest first) and then --front, each
// through the policy's frame path (decode, Pillow-exact resize to the model's front view size or --size,
// Emu3 normalisation) and the VQ encoder of M.svm. runtime/planner.h builds StructVLA's INTERLEAVE
// prompt and generates N frames of codes; the VQ decoder (M.svm's, or --vq V.svm's when M.svm was
// converted without it) draws them. Written to DIR:
//   frame_K.png, frame_K.jpg     each foreseen frame (K = 1..N), Emu3's postprocess of the decode
//   context.png                  the current frame as the tokenizer sees it (decode of its codes)
//   contact_sheet.png            current | foreseen 1..N | --truth (resized), 2-pixel white gaps
//   contact_sheet.svg            the same cells with the instruction and labels (the PNGs embedded)
//   codes.i32, context_codes.i32 the foreseen and the context codes (int32, row-major, frame after frame)
//   plan.json                    the settings and the measured times
#include <turbojpeg.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "kernels/kernels.h"
#include "runtime/image/frame_preprocessor.h"
#include "runtime/model_image.h"
#include "runtime/planner.h"
#include "runtime/policy_config.h"
#include "runtime/thread_pool.h"
#include "runtime/vq/vq_decoder.h"
#include "runtime/vq/vq_encoder.h"
#include "kernels/base/args.h"
#include "tools/cli/files.h"
#include "tools/cli/png.h"

namespace svla::tools::plan {
namespace {

using svla::Args;
namespace vq = runtime::vq;
namespace fs = std::filesystem;

constexpr int kMaxFrames = 64;  // foreseen frames in one plan (each a KV-cache reservation of h·w + 9 positions)

int usage(const Status& why = {}) {
    if (!why.ok()) std::fprintf(stderr, "svla-plan: %s\n", why.message());
    std::fprintf(stderr,
                 "usage: svla-plan --model M.svm --instruction TEXT --front F.jpg [--history DIR] --frames N\n"
                 "                 [--greedy | --seed S] -o DIR [--vq V.svm] [--truth T.jpg] [--size WxH] [--threads N]\n"
                 "                 [--top-k K] [--temperature X] [--context-header-frames T] [--null-header-frames T]\n"
                 "                 [--out-prompt FILE.i32]\n");
    return 2;
}

int fail(const Status& s) {
    std::fprintf(stderr, "svla-plan: %s\n", s.message());
    return 1;
}

struct Settings {
    std::string model, instruction, front, history, out, vq_model, truth, out_prompt;
    int frames = 0, threads = 1, width = 0, height = 0;
    runtime::PlannerOptions planner;
};

Status write_bytes(const std::string& path, const void* data, size_t n) {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return Error::make(ErrorCode::kIo, "cannot write %s", path.c_str());
    const bool ok = std::fwrite(data, 1, n, f) == n;
    if (std::fclose(f) != 0 || !ok) return Error::make(ErrorCode::kIo, "cannot write %s", path.c_str());
    return {};
}

Status write_jpeg(const std::string& path, const uint8_t* rgb, int w, int h) {
    tjhandle tj = tjInitCompress();
    if (!tj) return Error(ErrorCode::kInternal, "TurboJPEG: cannot create a compressor");
    unsigned char* out = nullptr;
    unsigned long size = 0;
    const int rc = tjCompress2(tj, rgb, w, w * 3, h, TJPF_RGB, &out, &size, TJSAMP_444, 95, TJFLAG_ACCURATEDCT);
    Status s = rc == 0 ? write_bytes(path, out, size) : Error::make(ErrorCode::kInternal, "TurboJPEG: %s", tjGetErrorStr2(tj));
    tjFree(out);
    tjDestroy(tj);
    return s;
}

std::string base64(const std::string& in) {
    static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    size_t i = 0;
    for (; i + 2 < in.size(); i += 3) {
        const uint32_t v = (uint8_t(in[i]) << 16) | (uint8_t(in[i + 1]) << 8) | uint8_t(in[i + 2]);
        for (int s = 18; s >= 0; s -= 6) out += t[(v >> s) & 63];
    }
    if (i < in.size()) {
        uint32_t v = uint8_t(in[i]) << 16;
        if (i + 1 < in.size()) v |= uint8_t(in[i + 1]) << 8;
        out += t[(v >> 18) & 63];
        out += t[(v >> 12) & 63];
        out += i + 1 < in.size() ? t[(v >> 6) & 63] : '=';
        out += '=';
    }
    return out;
}

std::string xml_escape(const std::string& s) {
    std::string o;
    for (char c : s) {
        if (c == '<') o += "&lt;";
        else if (c == '>') o += "&gt;";
        else if (c == '&') o += "&amp;";
        else if (c == '"') o += "&quot;";
        else o += c;
    }
    return o;
}

// Cells side by side with 2-pixel white gaps (inference_vision.py's save_pil_image_grid_with_title
// layout, one row); the SVG adds the title and a label under each cell.
struct Sheet {
    int w = 0, h = 0;
    std::vector<std::vector<uint8_t>> cells;
    std::vector<std::string> labels;

    Status write(const std::string& png_path, const std::string& svg_path, const std::string& title) const {
        constexpr int kPad = 2;
        const int n = static_cast<int>(cells.size());
        const int W = n * w + (n - 1) * kPad;
        std::vector<uint8_t> canvas(static_cast<size_t>(W) * h * 3, 255);
        for (int c = 0; c < n; c++)
            for (int y = 0; y < h; y++)
                std::memcpy(&canvas[(static_cast<size_t>(y) * W + c * (w + kPad)) * 3], &cells[c][static_cast<size_t>(y) * w * 3],
                            static_cast<size_t>(w) * 3);
        SVLA_TRY(cli::write_png_rgb8(png_path, canvas.data(), W, h));
        const int scale = std::max(1, 160 / std::max(1, h));  // small frames drawn larger (pixelated)
        const int cw = w * scale, ch = h * scale, gap = 6, top = 40, bottom = 24;
        const int SW = n * cw + (n - 1) * gap;
        std::string svg = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + std::to_string(SW + 20) + "\" height=\"" +
                          std::to_string(top + ch + bottom) + "\" font-family=\"sans-serif\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
        svg += "<text x=\"10\" y=\"26\" font-size=\"16\">" + xml_escape(title) + "</text>\n";
        for (int c = 0; c < n; c++) {
            const std::string png = cli::encode_png_rgb8(cells[c].data(), w, h);
            const int x = 10 + c * (cw + gap);
            svg += "<image x=\"" + std::to_string(x) + "\" y=\"" + std::to_string(top) + "\" width=\"" + std::to_string(cw) +
                   "\" height=\"" + std::to_string(ch) + "\" style=\"image-rendering:pixelated\" href=\"data:image/png;base64," +
                   base64(png) + "\"/>\n";
            svg += "<text x=\"" + std::to_string(x + cw / 2) + "\" y=\"" + std::to_string(top + ch + 16) +
                   "\" font-size=\"12\" text-anchor=\"middle\">" + xml_escape(labels[c]) + "</text>\n";
        }
        svg += "</svg>\n";
        return write_bytes(svg_path, svg.data(), svg.size());
    }
};

std::string json_escape(const std::string& s) {
    std::string o;
    for (char c : s) {
        if (c == '"' || c == '\\') o += '\\';
        if (static_cast<unsigned char>(c) < 0x20) continue;
        o += c;
    }
    return o;
}

int run_plan(const Settings& st) {
    auto image = runtime::ModelImage::open(st.model);
    if (!image.ok()) return fail(image.status());
    int width = st.width, height = st.height;
    if (width == 0) {
        auto pc = runtime::PolicyConfig::from_image(*image);
        if (!pc.ok()) return fail(pc.status().error().with_context("%s: no policy view size (give --size WxH)", st.model.c_str()));
        width = pc->view_width[0];
        height = pc->view_height[0];
    }
    auto vq_config = vq::VqConfig::from_model_image(*image);
    if (!vq_config.ok()) return fail(vq_config.status());
    const vq::ModelImageTensors tensors(*image, "vq.");
    auto enc_weights = vq::bind_vq_encoder_weights(*vq_config, tensors);
    if (!enc_weights.ok()) return fail(enc_weights.status());
    // The decoder: the model image's, else --vq's.
    std::optional<runtime::ModelImage> vq_image;
    const runtime::ModelImage* dec_image = &*image;
    if (!st.vq_model.empty()) {
        auto v = runtime::ModelImage::open(st.vq_model);
        if (!v.ok()) return fail(v.status());
        vq_image.emplace(std::move(*v));
        dec_image = &*vq_image;
    }
    auto dec_config = vq::VqConfig::from_model_image(*dec_image);
    if (!dec_config.ok()) return fail(dec_config.status());
    const vq::ModelImageTensors dec_tensors(*dec_image, "vq.");
    auto dec_weights = vq::bind_vq_decoder_weights(*dec_config, dec_tensors);
    if (!dec_weights.ok())
        return fail(dec_weights.status().error().with_context(
            "no VQ decoder in %s (convert the tokenizer with svla-convert --vq DIR and give it as --vq)",
            st.vq_model.empty() ? st.model.c_str() : st.vq_model.c_str()));

    auto pool = runtime::ThreadPool::create(std::max(1, st.threads));
    if (!pool.ok()) return fail(pool.status());
    vq::VqEncoderOptions eo;
    eo.width = width;
    eo.height = height;
    eo.parallel = (*pool)->as_parallel_for();
    auto encoder = vq::VqEncoder::create(*vq_config, *enc_weights, eo);
    if (!encoder.ok()) return fail(encoder.status());
    vq::VqDecoderOptions dopt;
    dopt.code_width = encoder->code_width();
    dopt.code_height = encoder->code_height();
    dopt.parallel = (*pool)->as_parallel_for();
    auto decoder = vq::VqDecoder::create(*dec_config, *dec_weights, dopt);
    if (!decoder.ok()) return fail(decoder.status());

    // The context frames: --history's JPEGs (by name), then --front.
    std::vector<std::string> inputs;
    if (!st.history.empty()) {
        std::error_code ec;
        for (const auto& e : fs::directory_iterator(st.history, ec)) {
            const std::string ext = e.path().extension().string();
            if (e.is_regular_file() && (ext == ".jpg" || ext == ".jpeg" || ext == ".JPG")) inputs.push_back(e.path().string());
        }
        if (ec) return fail(Error::make(ErrorCode::kIo, "cannot list %s", st.history.c_str()));
        std::sort(inputs.begin(), inputs.end());
    }
    inputs.push_back(st.front);
    runtime::PlannerOptions po = st.planner;
    po.code_width = encoder->code_width();
    po.code_height = encoder->code_height();
    po.max_frames = std::max(st.frames, 1);
    po.max_context_frames = static_cast<int>(inputs.size());
    po.parallel = (*pool)->as_parallel_for();
    auto planner = runtime::Planner::create(*image, po);
    if (!planner.ok()) return fail(planner.status());
    if (Status s = planner->set_instruction(st.instruction); !s.ok()) return fail(s);

    runtime::image::FrameConfig fc;
    fc.width = width;
    fc.height = height;
    auto pre = runtime::image::FramePreprocessor::create(fc);
    if (!pre.ok()) return fail(pre.status());
    const size_t hw = encoder->code_count();
    std::vector<float> chw(pre->output_floats());
    std::vector<int32_t> context(hw * inputs.size());
    std::vector<const int32_t*> context_ptrs;
    double encode_ms = 0;
    for (size_t i = 0; i < inputs.size(); i++) {
        auto bytes = cli::read_file(inputs[i]);
        if (!bytes.ok()) return fail(bytes.status());
        Status s = pre->from_jpeg(reinterpret_cast<const uint8_t*>(bytes->data()), bytes->size(), chw.data(), chw.size());
        if (s.ok()) s = encoder->encode(chw.data(), chw.size(), context.data() + i * hw, hw);
        if (!s.ok()) return fail(s.error().with_context("%s", inputs[i].c_str()));
        encode_ms += encoder->timing().total_ms;
        context_ptrs.push_back(context.data() + i * hw);
    }
    std::vector<int32_t> codes(hw * st.frames);
    if (Status s = planner->plan(context_ptrs.data(), static_cast<int>(inputs.size()), st.frames, codes.data(), codes.size()); !s.ok())
        return fail(s);
    const runtime::PlannerTiming pt = planner->timing();
    if (!st.out_prompt.empty()) {
        if (Status s = write_bytes(st.out_prompt, planner->prompt_ids(), sizeof(int32_t) * planner->prompt_length()); !s.ok())
            return fail(s);
    }

    std::error_code ec;
    fs::create_directories(st.out, ec);
    if (ec) return fail(Error::make(ErrorCode::kIo, "cannot create %s", st.out.c_str()));
    const int W = decoder->width(), H = decoder->height();
    Sheet sheet;
    sheet.w = W;
    sheet.h = H;
    std::vector<uint8_t> rgb(static_cast<size_t>(W) * H * 3);
    auto draw = [&](const int32_t* grid, const std::string& png, const std::string& jpg) -> Status {
        SVLA_TRY(decoder->decode(grid, hw));
        vq::emu3_postprocess_rgb8(decoder->image(), W, H, rgb.data());
        SVLA_TRY(cli::write_png_rgb8(png, rgb.data(), W, H));
        if (!jpg.empty()) SVLA_TRY(write_jpeg(jpg, rgb.data(), W, H));
        sheet.cells.push_back(rgb);
        return {};
    };
    if (Status s = draw(context_ptrs.back(), st.out + "/context.png", ""); !s.ok()) return fail(s);
    sheet.labels.push_back("current (VQ)");
    double decode_ms = 0;
    for (int f = 0; f < st.frames; f++) {
        const std::string stem = st.out + "/frame_" + std::to_string(f + 1);
        if (Status s = draw(codes.data() + f * hw, stem + ".png", stem + ".jpg"); !s.ok()) return fail(s);
        decode_ms += decoder->timing().total_ms;
        sheet.labels.push_back("foreseen " + std::to_string(f + 1));
    }
    if (!st.truth.empty()) {
        auto bytes = cli::read_file(st.truth);
        if (!bytes.ok()) return fail(bytes.status());
        Status s = pre->from_jpeg(reinterpret_cast<const uint8_t*>(bytes->data()), bytes->size(), chw.data(), chw.size());
        if (!s.ok()) return fail(s.error().with_context("%s", st.truth.c_str()));
        const auto r = pre->resized();
        sheet.cells.emplace_back(r.data, r.data + static_cast<size_t>(W) * H * 3);
        sheet.labels.push_back("true next keystep");
    }
    if (Status s = sheet.write(st.out + "/contact_sheet.png", st.out + "/contact_sheet.svg", st.instruction); !s.ok()) return fail(s);
    if (Status s = write_bytes(st.out + "/codes.i32", codes.data(), codes.size() * sizeof(int32_t)); !s.ok()) return fail(s);
    if (Status s = write_bytes(st.out + "/context_codes.i32", context.data(), context.size() * sizeof(int32_t)); !s.ok()) return fail(s);

    const double per_frame = (pt.prefill_ms + pt.generate_ms) / st.frames + decode_ms / st.frames;
    char json[1024];
    std::snprintf(json, sizeof json,
                  "{\"instruction\": \"%s\", \"frames\": %d, \"context_frames\": %zu, \"code_grid\": [%d, %d], \"image\": [%d, %d], "
                  "\"greedy\": %s, \"seed\": %llu, \"top_k\": %d, \"temperature\": %g, \"isa\": \"%s\", \"threads\": %d, "
                  "\"prompt_tokens\": %d, \"generated_tokens\": %d, \"encode_ms\": %.2f, \"prefill_ms\": %.2f, "
                  "\"generate_ms\": %.2f, \"decode_ms\": %.2f, \"ms_per_foreseen_frame\": %.2f}\n",
                  json_escape(st.instruction).c_str(), st.frames, inputs.size(), po.code_width, po.code_height, W, H,
                  po.sampling.greedy ? "true" : "false", static_cast<unsigned long long>(po.sampling.seed), po.sampling.top_k,
                  static_cast<double>(po.sampling.temperature), kernels::isa_name(kernels::active().isa), st.threads,
                  pt.prompt_tokens, pt.tokens, encode_ms, pt.prefill_ms, pt.generate_ms, decode_ms, per_frame);
    if (Status s = write_bytes(st.out + "/plan.json", json, std::strlen(json)); !s.ok()) return fail(s);
    std::fprintf(stderr,
                 "svla-plan: %d frame(s) of %dx%d codes from %zu context frame(s): encode %.1f ms, prompt %d tokens %.1f ms, "
                 "generate %d tokens %.1f ms (%.2f ms/token), VQ decode %.1f ms; %.1f ms per foreseen frame -> %s\n",
                 st.frames, po.code_width, po.code_height, inputs.size(), encode_ms, pt.prompt_tokens, pt.prefill_ms, pt.tokens,
                 pt.generate_ms, pt.generate_ms / std::max(1, pt.tokens), decode_ms, per_frame, st.out.c_str());
    return 0;
}

}  // namespace

int run(int argc, char** argv) {
    Args a(argc, argv);
    Settings st;
    const char* size = nullptr;
    long long seed = 1;
    double temperature = st.planner.sampling.temperature;
    bool seeded = false;
    while (a.more() && (a.at_option() || std::strcmp(a.peek(), "-o") == 0)) {
        if (std::strcmp(a.peek(), "-o") == 0) {
            a.next();
            if (!a.more()) return usage(Error(ErrorCode::kInvalidArgument, "-o needs a directory"));
            st.out = a.next();
        }
        else if (a.flag("help")) {
            usage();
            return 0;
        }
        else if (a.option("model", &st.model)) {}
        else if (a.option("instruction", &st.instruction)) {}
        else if (a.option("front", &st.front)) {}
        else if (a.option("history", &st.history)) {}
        else if (a.option("frames", &st.frames)) {}
        else if (a.option("out", &st.out)) {}
        else if (a.option("vq", &st.vq_model)) {}
        else if (a.option("truth", &st.truth)) {}
        else if (a.option("out-prompt", &st.out_prompt)) {}
        else if (a.option("threads", &st.threads)) {}
        else if (a.option("size", &size)) {
            if (a.ok() && std::sscanf(size, "%dx%d", &st.width, &st.height) != 2) return usage();
        }
        else if (a.flag("greedy")) st.planner.sampling.greedy = true;
        else if (a.option("seed", &seed)) seeded = true;
        else if (a.option("top-k", &st.planner.sampling.top_k)) {}
        else if (a.option("temperature", &temperature)) {}
        else if (a.option("context-header-frames", &st.planner.context_header_frames)) {}
        else if (a.option("null-header-frames", &st.planner.null_header_frames)) {}
        else return usage(a.unexpected());
    }
    if (!a.ok()) return usage(a.status());
    if (a.more() || st.model.empty() || st.instruction.empty() || st.front.empty() || st.out.empty()) return usage();
    if (st.frames < 1 || st.frames > kMaxFrames)
        return usage(Error::make(ErrorCode::kInvalidArgument, "--frames %d is not in 1..%d", st.frames, kMaxFrames));
    if (st.threads < 1 || st.threads > 256) return usage(Error::make(ErrorCode::kInvalidArgument, "--threads %d", st.threads));
    if (seeded && st.planner.sampling.greedy) return usage(Error(ErrorCode::kInvalidArgument, "--greedy and --seed exclude each other"));
    if (seed < 0) return usage(Error(ErrorCode::kInvalidArgument, "--seed must be >= 0"));
    st.planner.sampling.seed = static_cast<uint64_t>(seed);
    st.planner.sampling.temperature = static_cast<float>(temperature);
    return run_plan(st);
}

}  // namespace svla::tools::plan

int main(int argc, char** argv) { return svla::tools::plan::run(argc, argv); }
