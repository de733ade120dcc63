// svla-keysteps — episodes and the readers for every input form.
//
// An episode is T steps of actions [T, D] (xyz delta, rotation delta, gripper last) with optional
// per-step image paths (or JPEG bytes) and a language instruction. Readers stream: they hand each
// episode to a callback as soon as it is complete and reuse its buffers, so a dataset of any size
// is read in the memory of its longest episode.
//
// Forms (docs/keysteps.md, "Input"):
//   json      {"episodes": [{"episode_id", "language_instruction", "action": [[...], ...],
//              "image_0_files": [...]}, ...]}  (or a top-level list of such objects)
//   npz       NumPy .npz: `action` [E, T, D] (+ optional `lengths` [E]) or [N, D] + `episode_index` [N];
//             optional `language_instruction`, `episode_id`, `image_0_files` [E, T], names
//   csv       one row per step: episode_id, [step,] action_0 .. action_{D-1}, optional
//             language_instruction, image, episode_name, task_name
//   tfrecord  RLDS / TFDS episodes as tf.train.Example records (steps/action, steps/is_first,
//             steps/language_instruction, steps/observation/image_0, episode_metadata/*)
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "kernels/base/status.h"

namespace svla::tools::keysteps {

struct Episode {
    int64_t index = 0;                   // position in the input: the reference's episode_id
    int steps = 0;                       // T
    int dims = 0;                        // D
    std::vector<double> action;          // T x D row-major, as read (float32 inputs widened exactly)
    std::string instruction;             // may be empty
    std::string source_id;               // the input's own episode id, if it has one
    std::optional<std::string> episode_name, task_name, task, name;
    std::vector<std::string> image_paths;  // per step, or empty
    std::vector<std::string> image_jpeg;   // per step JPEG bytes (TFRecord, when asked for)

    void clear();  // empties everything, keeps the capacity
    double at(int t, int d) const { return action[static_cast<size_t>(t) * static_cast<size_t>(dims) + static_cast<size_t>(d)]; }
};

enum class InputFormat { kAuto, kJson, kNpz, kCsv, kTfrecord };
const char* format_name(InputFormat format);
Result<InputFormat> parse_format(const std::string& name);
// By extension (.json, .npz, .csv, .tfrecord / .tfrecord-00000-of-00001 / .tfrec), else by content.
InputFormat guess_format(const std::string& path, const uint8_t* head, size_t head_size);

struct ReadOptions {
    InputFormat format = InputFormat::kAuto;
    bool load_image_bytes = false;                     // TFRecord: keep the per-step JPEG bytes
    std::string image_feature = "steps/observation/image_0";
    int64_t limit = -1;                                // stop after this many episodes (-1: all)
    uint64_t max_steps = 1u << 22;                     // longer episodes are refused as hostile
    int max_dims = 256;
    uint64_t max_record_bytes = 1ull << 31;            // TFRecord record / npz member limit
};

// Called once per episode in input order; an error stops the read and is returned.
using EpisodeSink = std::function<Status(Episode&)>;

// Random-access bytes (a file or a buffer) under the readers.
class ByteSource {
public:
    virtual ~ByteSource() = default;
    virtual uint64_t size() const = 0;
    virtual Status read_at(uint64_t offset, void* dst, size_t n) const = 0;  // exactly n bytes
    virtual const std::string& name() const = 0;
};
Result<std::unique_ptr<ByteSource>> open_file_source(const std::string& path);
std::unique_ptr<ByteSource> memory_source(const void* data, size_t size, std::string name);

Status read_episodes(const std::string& path, const ReadOptions& options, const EpisodeSink& sink);
Status read_episodes(const ByteSource& source, const ReadOptions& options, const EpisodeSink& sink);

// One reader per form (a resolved format; used by read_episodes and the fuzz target).
Status read_json_episodes(const ByteSource& src, const ReadOptions& options, const EpisodeSink& sink);
Status read_npz_episodes(const ByteSource& src, const ReadOptions& options, const EpisodeSink& sink);
Status read_csv_episodes(const ByteSource& src, const ReadOptions& options, const EpisodeSink& sink);
Status read_tfrecord_episodes(const ByteSource& src, const ReadOptions& options, const EpisodeSink& sink);

// CRC-32C (Castagnoli) and TFRecord's masked form ((crc >> 15 | crc << 17) + 0xa282ead8).
uint32_t crc32c(const void* data, size_t n, uint32_t crc = 0);
inline uint32_t tfrecord_mask_crc(uint32_t crc) { return ((crc >> 15) | (crc << 17)) + 0xa282ead8u; }

// Checks an episode before it reaches a sink: T x D consistent, limits, image list length.
Status check_episode_shape(const Episode& ep, const ReadOptions& options, const std::string& where);

}  // namespace svla::tools::keysteps
