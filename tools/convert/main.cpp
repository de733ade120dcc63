// svla-convert — builds a model image (.svm) from a llama2.c checkpoint, a GGUF file or a Hugging
// Face folder. See docs/cli.md.
#include <cstdio>
#include <string>

#include "runtime/model_image.h"
#include "tools/convert/convert.h"
#include "tools/convert/vq_convert.h"

namespace {
void usage() {
    std::fprintf(stderr,
                 "usage: svla-convert --llama2c FILE.bin --tokenizer TOK.bin -o OUT.svm\n"
                 "       svla-convert --gguf FILE.gguf -o OUT.svm\n"
                 "       svla-convert --hf DIR -o OUT.svm\n"
                 "       svla-convert --vq DIR -o OUT.svm     (Emu3-VisionTokenizer: VQ encoder, quant_conv, codebook)\n"
                 "  options: --f32   widen every weight matrix to f32 (default: keep f32/f16/bf16/q8_0 as stored)\n");
}
}  // namespace

int main(int argc, char** argv) {
    std::string llama2c, tokenizer, gguf, hf, vq, out;
    svla::tools::ConvertOptions options;
    for (int i = 1; i < argc; i++) {
        const std::string a = argv[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= argc) {
                std::fprintf(stderr, "svla-convert: %s needs a value\n", a.c_str());
                std::exit(2);
            }
            return argv[++i];
        };
        if (a == "--llama2c") llama2c = value();
        else if (a == "--tokenizer") tokenizer = value();
        else if (a == "--gguf") gguf = value();
        else if (a == "--hf") hf = value();
        else if (a == "--vq") vq = value();
        else if (a == "-o" || a == "--output") out = value();
        else if (a == "--f32") options.weights_to_f32 = true;
        else if (a == "-h" || a == "--help") { usage(); return 0; }
        else {
            std::fprintf(stderr, "svla-convert: unknown argument %s\n", a.c_str());
            usage();
            return 2;
        }
    }
    const int inputs = !llama2c.empty() + !gguf.empty() + !hf.empty() + !vq.empty();
    if (inputs != 1 || out.empty() || (!llama2c.empty() && tokenizer.empty())) {
        usage();
        return 2;
    }
    svla::Status s;
    if (!llama2c.empty()) s = svla::tools::convert_llama2c(llama2c, tokenizer, out, options);
    else if (!gguf.empty()) s = svla::tools::convert_gguf(gguf, out, options);
    else if (!vq.empty()) s = svla::tools::convert_vq(vq, out);
    else s = svla::tools::convert_hf(hf, out, options);
    if (!s.ok()) {
        std::fprintf(stderr, "svla-convert: %s\n", s.message());
        return 1;
    }
    auto img = svla::runtime::ModelImage::open(out);  // read back: what was written must load
    if (!img.ok()) {
        std::fprintf(stderr, "svla-convert: the written image does not load: %s\n", img.message());
        return 1;
    }
    std::fprintf(stderr, "svla-convert: wrote %s (%zu tensors, %llu bytes)\n", out.c_str(), img->tensors().size(),
                 static_cast<unsigned long long>(img->file_size()));
    return 0;
}
