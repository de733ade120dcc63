// svla tests — camera-like JPEGs for the decoder tests, made with TurboJPEG's encoder from the real
// BridgeData frames in tests/data (a real frame enlarged to camera size, plus a fine pattern so that
// every DCT frequency is exercised).
#pragma once

#include <turbojpeg.h>

#include <cstdint>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "runtime/image/resize.h"
#include "tests/support/test_paths.h"

namespace svla::test {

inline std::vector<uint8_t> read_bytes(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

// The first frame of the first BridgeData episode (64×64 real camera JPEG).
inline std::string bridge_frame_path(int episode = 0, int t = 0) {
    static const char* kEpisodes[] = {
        "ep00_put_cup_from_counter_or_drying_rack_into_sink_5", "ep01_flip_pot_upright_which_is_in_sink_0",
        "ep02_flip_pot_upright_which_is_in_sink_1", "ep03_turn_lever_vertical_to-front_3",
        "ep04_put_carrot_on_plate_2"};
    char name[32];
    std::snprintf(name, sizeof name, "image_0_t%02d.jpg", t);
    return data_path(std::string("bridge_v1_octo_debug/frames/") + kEpisodes[episode % 5] + "/" + name);
}

// Packed RGB of width × height: a real frame (already decoded, 64×64) enlarged with the bicubic
// resizer, with a deterministic fine pattern added.
inline std::vector<uint8_t> camera_like_rgb(const std::vector<uint8_t>& frame64, int width, int height) {
    auto r = runtime::image::BicubicResizer::create(64, 64, width, height);
    std::vector<uint8_t> out(runtime::image::packed_rgb_bytes(width, height));
    if (!r.ok() || !r->resize(runtime::image::packed_rgb(frame64.data(), 64, 64),
                              runtime::image::packed_rgb(out.data(), width, height)).ok())
        return {};
    for (size_t i = 0; i < out.size(); i++) {
        const int v = out[i] + static_cast<int>(static_cast<uint32_t>(i * 2654435761u) >> 29) - 4;
        out[i] = static_cast<uint8_t>(v < 0 ? 0 : v > 255 ? 255 : v);
    }
    return out;
}

// TurboJPEG-encoded JPEG of packed RGB (TJPF_RGB) or CMYK (TJPF_CMYK) pixels.
inline std::vector<uint8_t> encode_jpeg(const uint8_t* pixels, int width, int height, int subsampling, int quality,
                                        bool progressive, int pixel_format = TJPF_RGB) {
    tjhandle tj = tjInitCompress();
    unsigned char* buf = nullptr;
    unsigned long size = 0;
    const int pitch = width * tjPixelSize[pixel_format];
    const int flags = progressive ? TJFLAG_PROGRESSIVE : 0;
    std::vector<uint8_t> out;
    if (tjCompress2(tj, pixels, width, pitch, height, pixel_format, &buf, &size, subsampling, quality, flags) == 0)
        out.assign(buf, buf + size);
    tjFree(buf);
    tjDestroy(tj);
    return out;
}

}  // namespace svla::test
