// JPEG decoding with libjpeg-turbo (see jpeg_decoder.h).
#include "runtime/image/jpeg_decoder.h"

#include <csetjmp>
#include <cstdio>
#include <cstring>

#include <jerror.h>
#include <jpeglib.h>
#include <turbojpeg.h>

#include "runtime/image/jpeg_arena.h"

namespace svla::runtime::image {

JpegScale JpegScale::covering(int width, int height, int min_width, int min_height) {
    for (int num = 1; num < kDenom; num++) {
        const JpegScale s{num};
        if (s.apply(width) >= min_width && s.apply(height) >= min_height) return s;
    }
    return JpegScale{};
}

size_t jpeg_arena_bytes_for(int max_width, int max_height) {
    const size_t w = static_cast<size_t>(max_width), h = static_cast<size_t>(max_height);
    // Whole-image coefficients (progressive or multi-scan): per component at most one 128-byte
    // block per 8×8 pixels, plus up to 4 blocks of MCU padding per side at sampling factor 4.
    const size_t coefficients = 3 * (w / 8 + 5) * (h / 8 + 5) * sizeof(JBLOCK);
    // Sample rows of the main, context and upsampling buffers: at most a few dozen padded rows per
    // component (libjpeg sizes them from v_samp_factor · DCT scaled size, ≤ 4 · 8, with context).
    const size_t sample_rows = 3 * 160 * (w + 256);
    constexpr size_t kTablesAndControl = 1 << 20;  // Huffman/quant tables, module records, slack
    return coefficients + sample_rows + kTablesAndControl;
}

namespace {

// libjpeg reports errors by calling error_exit, which must not return: it jumps back to the
// decoder's setjmp. Warnings come through emit_message(level −1); they jump too (see the header).
struct ErrorManager {
    jpeg_error_mgr pub;
    std::jmp_buf jump;
    char message[JMSG_LENGTH_MAX];
    bool scan_limit_hit;
};

[[noreturn]] void jump_with_message(j_common_ptr cinfo) {
    auto* err = reinterpret_cast<ErrorManager*>(cinfo->err);
    (*cinfo->err->format_message)(cinfo, err->message);
    std::longjmp(err->jump, 1);
}

void on_error_exit(j_common_ptr cinfo) { jump_with_message(cinfo); }

void on_emit_message(j_common_ptr cinfo, int msg_level) {
    if (msg_level < 0) jump_with_message(cinfo);  // a warning: corrupt data, refuse the frame
}

void on_output_message(j_common_ptr) {}  // never print to stderr from the policy step

struct ScanLimit {
    jpeg_progress_mgr pub;
    int max_scans;
};

void on_progress(j_common_ptr cinfo) {
    if (!cinfo->is_decompressor) return;
    auto* d = reinterpret_cast<j_decompress_ptr>(cinfo);
    const auto* limit = reinterpret_cast<const ScanLimit*>(cinfo->progress);
    if (d->input_scan_number > limit->max_scans) {
        reinterpret_cast<ErrorManager*>(cinfo->err)->scan_limit_hit = true;
        ERREXIT(cinfo, JERR_NOT_COMPILED);  // message replaced by the decoder
    }
}

bool color_space_decodable(J_COLOR_SPACE cs) {
    return cs == JCS_GRAYSCALE || cs == JCS_YCbCr || cs == JCS_RGB;
}

}  // namespace

struct JpegDecoder::Impl {
    JpegDecoderConfig config;
    jpeg_decompress_struct cinfo{};
    ErrorManager err{};
    ScanLimit scan_limit{};
    detail::JpegArena arena;
    std::unique_ptr<uint8_t[]> arena_block;
    tjhandle tj = nullptr;

    ~Impl() {
        jpeg_destroy_decompress(&cinfo);
        if (tj) tjDestroy(tj);
    }

    Status start(const JpegDecoderConfig& c) {
        config = c;
        cinfo.err = jpeg_std_error(&err.pub);
        err.pub.error_exit = on_error_exit;
        err.pub.emit_message = on_emit_message;
        err.pub.output_message = on_output_message;
        if (setjmp(err.jump)) return Error::make(ErrorCode::kInternal, "libjpeg failed to start: %s", err.message);
        jpeg_create_decompress(&cinfo);
        // The TurboJPEG backend uses this instance only to read headers, which needs little memory.
        const size_t bytes = c.backend == JpegBackend::kFixedArena ? jpeg_arena_bytes_for(c.max_width, c.max_height)
                                                                  : size_t{1} << 20;
        arena_block.reset(new (std::nothrow) uint8_t[bytes]);
        if (!arena_block)
            return Error::make(ErrorCode::kOutOfMemory, "JPEG decoder: cannot reserve %zu bytes for libjpeg", bytes);
        detail::install_jpeg_arena(&cinfo, &arena, arena_block.get(), bytes);
        scan_limit.pub.progress_monitor = on_progress;
        scan_limit.max_scans = c.max_scans;
        cinfo.progress = &scan_limit.pub;
        if (c.backend == JpegBackend::kTurboJpeg) {
            tj = tjInitDecompress();
            if (!tj) return Error::make(ErrorCode::kInternal, "TurboJPEG: tjInitDecompress failed: %s", tjGetErrorStr2(nullptr));
        }
        return {};
    }

    // The error libjpeg jumped out with, in words a person can act on.
    Error refusal(size_t size) const {
        if (err.scan_limit_hit)
            return Error::make(ErrorCode::kCorrupt, "JPEG frame (%zu bytes) has more than %d progressive scans", size,
                               config.max_scans);
        if (arena.exhausted)
            return Error::make(ErrorCode::kOutOfMemory,
                               "JPEG frame (%zu bytes) needs more than the %zu bytes reserved for frames up to %dx%d",
                               size, arena.capacity, config.max_width, config.max_height);
        return Error::make(ErrorCode::kCorrupt, "JPEG frame (%zu bytes) refused: %s", size, err.message);
    }

    Status check_header(const JpegHeader& h) const {
        if (h.width > config.max_width || h.height > config.max_height)
            return Error::make(ErrorCode::kInvalidArgument, "JPEG frame is %dx%d, larger than the configured maximum %dx%d",
                               h.width, h.height, config.max_width, config.max_height);
        return {};
    }

    // Everything between setjmp and the end of libjpeg's work stays in this one function, which
    // holds no object with a destructor. Returns false when libjpeg jumped out (see refusal()).
    // `outcome` carries refusals decided here (size, colour space, capacity).
    bool run_libjpeg(const uint8_t* jpeg, size_t size, uint8_t* out, size_t capacity, JpegScale scale,
                     DecodedFrame* frame, Status* outcome) {
        err.scan_limit_hit = false;
        arena.exhausted = false;
        if (setjmp(err.jump)) {
            jpeg_abort_decompress(&cinfo);
            return false;
        }
        jpeg_mem_src(&cinfo, jpeg, static_cast<unsigned long>(size));
        if (jpeg_read_header(&cinfo, TRUE) != JPEG_HEADER_OK) {
            *outcome = Error::make(ErrorCode::kCorrupt, "JPEG stream of %zu bytes holds tables only, no image", size);
            jpeg_abort_decompress(&cinfo);
            return true;
        }
        frame->source = {static_cast<int>(cinfo.image_width), static_cast<int>(cinfo.image_height),
                         cinfo.num_components, cinfo.progressive_mode != 0};
        if (!out) {  // header only
            jpeg_abort_decompress(&cinfo);
            return true;
        }
        *outcome = check_header(frame->source);
        if (outcome->ok() && !color_space_decodable(cinfo.jpeg_color_space))
            *outcome = Error::make(ErrorCode::kUnsupported,
                                   "JPEG frame has colour space %d with %d components; only grey, YCbCr and RGB decode to RGB",
                                   static_cast<int>(cinfo.jpeg_color_space), cinfo.num_components);
        if (!outcome->ok()) {
            jpeg_abort_decompress(&cinfo);
            return true;
        }
        cinfo.out_color_space = JCS_RGB;
        cinfo.dct_method = JDCT_ISLOW;
        cinfo.do_fancy_upsampling = TRUE;
        cinfo.scale_num = static_cast<unsigned>(scale.num);
        cinfo.scale_denom = JpegScale::kDenom;
        jpeg_calc_output_dimensions(&cinfo);
        const size_t stride = static_cast<size_t>(cinfo.output_width) * kRgbChannels;
        if (stride * cinfo.output_height > capacity) {
            *outcome = Error::make(ErrorCode::kInvalidArgument, "JPEG frame decodes to %ux%u RGB (%zu bytes), buffer holds %zu",
                                   cinfo.output_width, cinfo.output_height, stride * cinfo.output_height, capacity);
            jpeg_abort_decompress(&cinfo);
            return true;
        }
        jpeg_start_decompress(&cinfo);
        while (cinfo.output_scanline < cinfo.output_height) {
            JSAMPROW rows[4];
            const JDIMENSION first = cinfo.output_scanline;
            const JDIMENSION n = cinfo.output_height - first < 4 ? cinfo.output_height - first : 4;
            for (JDIMENSION r = 0; r < n; r++) rows[r] = out + (first + r) * stride;
            if (jpeg_read_scanlines(&cinfo, rows, n) == 0) ERREXIT(&cinfo, JERR_INPUT_EOF);  // cannot suspend on memory
        }
        jpeg_finish_decompress(&cinfo);
        frame->width = static_cast<int>(cinfo.output_width);
        frame->height = static_cast<int>(cinfo.output_height);
        frame->scale = scale;
        return true;
    }

    Result<DecodedFrame> decode_libjpeg(const uint8_t* jpeg, size_t size, uint8_t* out, size_t capacity, JpegScale scale) {
        DecodedFrame frame;
        Status outcome;
        if (!run_libjpeg(jpeg, size, out, capacity, scale, &frame, &outcome)) return refusal(size);
        if (!outcome.ok()) return outcome.error();
        return frame;
    }

    Result<DecodedFrame> decode_turbojpeg(const uint8_t* jpeg, size_t size, uint8_t* out, size_t capacity, JpegScale scale) {
        DecodedFrame frame;
        int width = 0, height = 0, subsampling = 0, colorspace = 0;
        if (tjDecompressHeader3(tj, jpeg, static_cast<unsigned long>(size), &width, &height, &subsampling, &colorspace) != 0) {
            const Error e = Error::make(ErrorCode::kCorrupt, "JPEG frame (%zu bytes) refused: %s", size, tjGetErrorStr2(tj));
            // libjpeg-turbo 2.1's tjDecompressHeader3 returns from an error without aborting the
            // decompressor, so the handle stays mid-header and misreads the next frame ("Bogus
            // Huffman table definition"). A fresh handle is the only reset the API offers.
            tjDestroy(tj);
            tj = tjInitDecompress();
            if (!tj) return Error(ErrorCode::kOutOfMemory, "TurboJPEG: cannot re-create the decompressor");
            return e;
        }
        frame.source = {width, height, colorspace == TJCS_GRAY ? 1 : 3, false};
        SVLA_TRY(check_header(frame.source));
        if (colorspace == TJCS_CMYK || colorspace == TJCS_YCCK)
            return Error::make(ErrorCode::kUnsupported, "JPEG frame is CMYK/YCCK; only grey, YCbCr and RGB decode to RGB");
        const int ow = scale.apply(width), oh = scale.apply(height);
        const size_t bytes = static_cast<size_t>(ow) * oh * kRgbChannels;
        if (bytes > capacity)
            return Error::make(ErrorCode::kInvalidArgument, "JPEG frame decodes to %dx%d RGB (%zu bytes), buffer holds %zu", ow,
                               oh, bytes, capacity);
        // TJFLAG_STOPONWARNING: warnings are errors here too. TJFLAG_LIMITSCANS: TurboJPEG's own
        // limit of 500 progressive scans (max_scans applies to the other backend).
        const int flags = TJFLAG_STOPONWARNING | TJFLAG_LIMITSCANS;
        if (tjDecompress2(tj, jpeg, static_cast<unsigned long>(size), out, ow, ow * kRgbChannels, oh, TJPF_RGB, flags) != 0)
            return Error::make(ErrorCode::kCorrupt, "JPEG frame (%zu bytes) refused (TurboJPEG %s): %s", size,
                               tjGetErrorCode(tj) == TJERR_WARNING ? "warning" : "error", tjGetErrorStr2(tj));
        frame.width = ow;
        frame.height = oh;
        frame.scale = scale;
        return frame;
    }
};

JpegDecoder::JpegDecoder(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
JpegDecoder::JpegDecoder(JpegDecoder&&) noexcept = default;
JpegDecoder& JpegDecoder::operator=(JpegDecoder&&) noexcept = default;
JpegDecoder::~JpegDecoder() = default;

Result<JpegDecoder> JpegDecoder::create(const JpegDecoderConfig& config) {
    if (config.max_width <= 0 || config.max_height <= 0 || config.max_width > JPEG_MAX_DIMENSION ||
        config.max_height > JPEG_MAX_DIMENSION)
        return Error::make(ErrorCode::kInvalidArgument, "JPEG decoder: maximum frame size %dx%d is out of range",
                           config.max_width, config.max_height);
    if (config.max_scans < 1)
        return Error::make(ErrorCode::kInvalidArgument, "JPEG decoder: max_scans must be at least 1, not %d", config.max_scans);
    auto impl = std::make_unique<Impl>();
    SVLA_TRY(impl->start(config));
    return JpegDecoder(std::move(impl));
}

Result<JpegHeader> JpegDecoder::read_header(const uint8_t* jpeg, size_t size) {
    if (!jpeg || size == 0) return Error(ErrorCode::kCorrupt, "JPEG frame is empty");
    SVLA_ASSIGN_OR_RETURN(DecodedFrame frame, impl_->decode_libjpeg(jpeg, size, nullptr, 0, {}));
    return frame.source;
}

Result<DecodedFrame> JpegDecoder::decode(const uint8_t* jpeg, size_t size, uint8_t* out, size_t capacity, JpegScale scale) {
    if (!jpeg || size == 0) return Error(ErrorCode::kCorrupt, "JPEG frame is empty");
    if (!out) return Error(ErrorCode::kInvalidArgument, "JPEG decode: no output buffer");
    if (scale.num < 1 || scale.num > JpegScale::kDenom)
        return Error::make(ErrorCode::kInvalidArgument, "JPEG decode: scale %d/8 is not one of 1/8 .. 8/8", scale.num);
    if (impl_->config.backend == JpegBackend::kTurboJpeg) return impl_->decode_turbojpeg(jpeg, size, out, capacity, scale);
    return impl_->decode_libjpeg(jpeg, size, out, capacity, scale);
}

const JpegDecoderConfig& JpegDecoder::config() const { return impl_->config; }
size_t JpegDecoder::arena_bytes() const {
    return impl_->config.backend == JpegBackend::kFixedArena ? impl_->arena.capacity : 0;
}
size_t JpegDecoder::arena_peak_bytes() const {
    return impl_->config.backend == JpegBackend::kFixedArena ? impl_->arena.peak : 0;
}

}  // namespace svla::runtime::image
