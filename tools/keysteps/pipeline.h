// svla-keysteps — the `extract` command as a library call: read episodes (streaming), normalise,
// extract keysteps, write the CSV(s), summary.json and optional plots.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "tools/keysteps/episode.h"
#include "tools/keysteps/extract.h"
#include "tools/keysteps/params.h"

namespace svla::tools::keysteps {

// q01 / q99 per action dimension, as UniVLA / StructVLA store them: {"norm_stats": {"<key>": {"q01":
// [...], "q99": [...], ...}}} or a flat {"q01": [...], "q99": [...]}.
struct NormStats {
    std::string key;
    std::vector<double> q01, q99;
};
Result<NormStats> load_norm_stats(const std::string& path, const std::string& key = "");

// a = clip(2 * (a - q01) / (q99 - q01 + 1e-8) - 1, -1, 1) per dimension, in float64 and in this
// order of operations (tools/pickle_gen/pickle_generation_*.py). NaN stays NaN.
Status normalize_actions(std::vector<double>& action, int steps, int dims, const NormStats& stats);

struct ExtractOptions {
    Params params;
    std::string input;                 // episodes file
    ReadOptions read;
    std::string out_dir;
    std::optional<NormStats> norm;
    bool test_mode = false;            // the reference's --test: first 10 episodes (real: 5)
    std::string plot_dir;              // --plot DIR: per-episode SVG + contact sheet
    int64_t plot_limit = -1;           // at most this many episodes plotted
    std::string image_root;            // relative image paths resolve against this (default: input's folder)
};

struct ExtractStats {
    int64_t episodes_read = 0;         // handed over by the reader
    int64_t episodes_detected = 0;     // with at least one step (the reference's count)
    int64_t episodes_skipped = 0;      // empty, too few dims (real), or bad change points (libero)
    int64_t steps = 0;
    int64_t rows = 0;
    std::array<int64_t, kKeystepTypeCount> counts{};
    RuleCounts rules{};
    int64_t plots = 0;
    double seconds_total = 0;          // wall time of the whole call
    double seconds_extract = 0;        // inside the extractor (the algorithm alone)
    double seconds_write = 0;          // formatting and writing rows
};

// Writes OUT/triplets_manifest.csv (bridge, libero) or OUT/keysteps.csv (real), and OUT/summary.json.
Result<ExtractStats> run_extract(const ExtractOptions& options);

// The reference's episode name fields.
// libero: episode_name if present, else task_name if present, else the index (even when empty).
std::string libero_episode_name(const Episode& ep);
// real: the first non-empty of episode_name, task_name, task, name, else "ep_<index>".
std::string real_episode_name(const Episode& ep);
// VLM_filter.py's instruction: language_instruction (as read) or, failing that, the first
// non-empty of task, task_name, episode_name, name; else "episode_<index>".
std::string instruction_of(const Episode& ep);

// Column names of the two CSV schemas.
const std::vector<std::string>& triplets_columns(bool libero);
const std::vector<std::string>& real_columns();

}  // namespace svla::tools::keysteps
