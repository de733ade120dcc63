// svla-keysteps — StructVLA's structured-frame (keystep) extraction from robot trajectories.
//
//   svla-keysteps extract --preset simpler|libero|real --in EPISODES --out DIR [options] [--<param> V ...]
//   svla-keysteps vlm-request --csv CSV --in EPISODES --out DIR [--images path|base64] [--max-side N]
//   svla-keysteps vlm-apply --csv CSV --responses DIR --out FILTERED.csv [--report FILE] [--allow-empty]
//   svla-keysteps presets            every parameter and its value in each preset
//
// docs/keysteps.md documents every command, flag and output column.
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "kernels/base/args.h"
#include "tools/keysteps/pipeline.h"
#include "tools/keysteps/vlm.h"

using namespace svla;
using namespace svla::tools::keysteps;

namespace {

constexpr int kExitError = 1, kExitUsage = 2, kExitRefused = 3;

void usage(std::FILE* f) {
    std::fprintf(f,
                 "usage:\n"
                 "  svla-keysteps extract --preset simpler|libero|real --in EPISODES --out DIR [options]\n"
                 "      --format auto|json|npz|csv|tfrecord   input form (default: by extension / content)\n"
                 "      --norm-stats FILE [--norm-key KEY]     normalise actions with q01/q99 first\n"
                 "      --logic bridge|libero|real            override the preset's rule set\n"
                 "      --test | --limit N                    first 10 (real: 5) / first N episodes\n"
                 "      --plot DIR [--plot-limit N] [--image-root DIR]   SVG + keystep contact sheet per episode\n"
                 "      --image-feature KEY                   TFRecord image feature (steps/observation/image_0)\n"
                 "      --stats                               throughput and rule counts on stderr\n"
                 "      --<param> VALUE                       any extractor parameter (svla-keysteps presets)\n"
                 "  svla-keysteps vlm-request --csv CSV --in EPISODES --out DIR [--images path|base64]\n"
                 "      [--max-side 448] [--image-root DIR] [--format F] [--image-feature KEY]\n"
                 "  svla-keysteps vlm-apply --csv CSV --responses DIR --out FILTERED.csv [--report FILE] [--allow-empty]\n"
                 "  svla-keysteps presets\n");
}

using svla::Args;

std::string dashed(std::string s) {
    for (char& c : s)
        if (c == '_') c = '-';
    return s;
}

int fail(const Status& s) {
    std::fprintf(stderr, "svla-keysteps: %s\n", s.message());
    return kExitError;
}

int cmd_presets() {
    const char* names[3] = {"simpler", "libero", "real"};
    Params ps[3];
    for (int i = 0; i < 3; ++i) ps[i] = preset_params(names[i]).value();
    std::printf("%-28s %-10s %-10s %-10s  used by\n", "parameter", "simpler", "libero", "real");
    std::printf("%-28s %-10s %-10s %-10s\n", "logic", "bridge", "libero", "real");
    for (const ParamFlag& f : param_flags())
        std::printf("%-28s %-10s %-10s %-10s  %s\n", f.name, param_value_text(ps[0], f).c_str(),
                    param_value_text(ps[1], f).c_str(), param_value_text(ps[2], f).c_str(), f.used_by);
    return 0;
}

int cmd_extract(Args& a) {
    ExtractOptions o;
    std::string preset, logic_override, norm_path, norm_key;
    bool stats = false;
    std::vector<std::pair<const ParamFlag*, std::string>> overrides;
    while (a.more()) {
        if (!a.at_option()) {
            std::fprintf(stderr, "svla-keysteps extract: unexpected argument '%s'\n", a.peek());
            return kExitUsage;
        }
        const std::string name = a.option_name();
        std::string key = dashed(name), val;
        if (key == "test") { a.next(); o.test_mode = true; continue; }
        if (key == "stats") { a.next(); stats = true; continue; }
        if (const ParamFlag* pf = find_param_flag(name)) {
            if (pf->kind == ParamFlag::Kind::kBool && !a.has_inline_value()) {
                a.next();
                overrides.emplace_back(pf, "true");  // store_true, as in the reference
                continue;
            }
            if (a.take_value(&val); !a.ok()) {
                std::fprintf(stderr, "svla-keysteps extract: %s\n", a.status().message());
                return kExitUsage;
            }
            overrides.emplace_back(pf, val);
            continue;
        }
        if (a.take_value(&val); !a.ok()) {
            std::fprintf(stderr, "svla-keysteps extract: --%s needs a value\n", key.c_str());
            return kExitUsage;
        }
        if (key == "preset" || key == "datasets") preset = val;
        else if (key == "in" || key == "dataset") o.input = val;
        else if (key == "out" || key == "out-dir") o.out_dir = val;
        else if (key == "logic" || key == "logic-profile") logic_override = val;
        else if (key == "norm-stats") norm_path = val;
        else if (key == "norm-key") norm_key = val;
        else if (key == "plot") o.plot_dir = val;
        else if (key == "plot-limit") o.plot_limit = std::atoll(val.c_str());
        else if (key == "image-root") o.image_root = val;
        else if (key == "image-feature") o.read.image_feature = val;
        else if (key == "limit") o.read.limit = std::atoll(val.c_str());
        else if (key == "format") {
            auto f = parse_format(val);
            if (!f.ok()) return fail(f.status());
            o.read.format = f.value();
        } else {
            std::fprintf(stderr, "svla-keysteps extract: unknown flag --%s (see svla-keysteps presets for parameters)\n",
                         name.c_str());
            return kExitUsage;
        }
    }
    if (preset.empty() || o.input.empty() || o.out_dir.empty()) {
        std::fprintf(stderr, "svla-keysteps extract: --preset, --in and --out are required\n");
        usage(stderr);
        return kExitUsage;
    }
    auto params = preset_params(preset);
    if (!params.ok()) return fail(params.status());
    o.params = params.value();
    if (!logic_override.empty()) {
        if (logic_override == "bridge") o.params.logic = Logic::kBridge;
        else if (logic_override == "libero") o.params.logic = Logic::kLibero;
        else if (logic_override == "real") o.params.logic = Logic::kReal;
        else {
            std::fprintf(stderr, "svla-keysteps extract: --logic must be bridge, libero or real\n");
            return kExitUsage;
        }
    }
    for (auto& [pf, val] : overrides) {
        Status s = set_param(o.params, *pf, val);
        if (!s.ok()) return fail(s);
    }
    if (!norm_path.empty()) {
        auto ns = load_norm_stats(norm_path, norm_key);
        if (!ns.ok()) return fail(ns.status());
        o.norm = ns.value();
    }
    auto r = run_extract(o);
    if (!r.ok()) return fail(r.status());
    const ExtractStats& st = r.value();
    const bool real = o.params.logic == Logic::kReal;
    std::fprintf(stderr, "svla-keysteps: %lld episodes (%lld steps, %lld skipped) -> %lld rows in %s/%s\n",
                 static_cast<long long>(st.episodes_read), static_cast<long long>(st.steps),
                 static_cast<long long>(st.episodes_skipped), static_cast<long long>(st.rows), o.out_dir.c_str(),
                 real ? "keysteps.csv" : "triplets_manifest.csv");
    if (stats) {
        auto rate = [](double n, double s) { return s > 0 ? n / s : 0.0; };
        std::fprintf(stderr, "  time: %.4f s total, %.4f s in the extractor, %.4f s formatting rows\n", st.seconds_total,
                     st.seconds_extract, st.seconds_write);
        std::fprintf(stderr, "  throughput: %.0f episodes/s, %.0f steps/s end to end (read, extract, write)\n",
                     rate(static_cast<double>(st.episodes_read), st.seconds_total), rate(static_cast<double>(st.steps), st.seconds_total));
        std::fprintf(stderr, "  extractor alone: %.0f episodes/s, %.0f steps/s\n",
                     rate(static_cast<double>(st.episodes_detected), st.seconds_extract),
                     rate(static_cast<double>(st.steps), st.seconds_extract));
        std::fprintf(stderr, "  rows:");
        for (int t = 0; t < kKeystepTypeCount; ++t)
            if (st.counts[static_cast<size_t>(t)])
                std::fprintf(stderr, " %s %lld", keystep_type_name(static_cast<KeystepType>(t)),
                             static_cast<long long>(st.counts[static_cast<size_t>(t)]));
        std::fprintf(stderr, "\n  rules fired:");
        for (int i = 0; i < kRuleCount; ++i)
            if (st.rules[static_cast<size_t>(i)])
                std::fprintf(stderr, " %s=%llu", rule_name(static_cast<Rule>(i)),
                             static_cast<unsigned long long>(st.rules[static_cast<size_t>(i)]));
        std::fprintf(stderr, "\n");
    }
    return 0;
}

int cmd_vlm_request(Args& a) {
    VlmRequestOptions o;
    while (a.more()) {
        const std::string flag = a.peek();
        std::string name = dashed(a.option_name()), val;
        if (!a.take_value(&val) || !a.ok()) {
            std::fprintf(stderr, "svla-keysteps vlm-request: bad argument '%s'\n", flag.c_str());
            return kExitUsage;
        }
        if (name == "csv") o.csv = val;
        else if (name == "in") o.episodes = val;
        else if (name == "out") o.out_dir = val;
        else if (name == "image-root") o.image_root = val;
        else if (name == "max-side") o.max_side = std::atoi(val.c_str());
        else if (name == "image-feature") o.read.image_feature = val;
        else if (name == "images") {
            if (val == "path") o.images = ImageMode::kPath;
            else if (val == "base64") o.images = ImageMode::kBase64;
            else {
                std::fprintf(stderr, "svla-keysteps vlm-request: --images must be path or base64\n");
                return kExitUsage;
            }
        } else if (name == "format") {
            auto f = parse_format(val);
            if (!f.ok()) return fail(f.status());
            o.read.format = f.value();
        } else {
            std::fprintf(stderr, "svla-keysteps vlm-request: unknown flag --%s\n", name.c_str());
            return kExitUsage;
        }
    }
    if (o.csv.empty() || o.episodes.empty() || o.out_dir.empty() || o.max_side < 8) {
        std::fprintf(stderr, "svla-keysteps vlm-request: --csv, --in and --out are required (--max-side >= 8)\n");
        return kExitUsage;
    }
    auto r = write_vlm_requests(o);
    if (!r.ok()) return fail(r.status());
    std::fprintf(stderr, "svla-keysteps: %lld request files (%lld candidates, %lld images embedded, %lld without image) in %s\n",
                 static_cast<long long>(r->episodes), static_cast<long long>(r->candidates),
                 static_cast<long long>(r->images_embedded), static_cast<long long>(r->images_missing), o.out_dir.c_str());
    return 0;
}

int cmd_vlm_apply(Args& a) {
    VlmApplyOptions o;
    while (a.more()) {
        const std::string flag = a.peek();
        if (dashed(flag) == "--allow-empty") {
            a.next();
            o.allow_empty = true;
            continue;
        }
        std::string name = dashed(a.option_name()), val;
        if (!a.take_value(&val) || !a.ok()) {
            std::fprintf(stderr, "svla-keysteps vlm-apply: bad argument '%s'\n", flag.c_str());
            return kExitUsage;
        }
        if (name == "csv") o.csv = val;
        else if (name == "responses") o.responses_dir = val;
        else if (name == "out") o.out_csv = val;
        else if (name == "report") o.report = val;
        else {
            std::fprintf(stderr, "svla-keysteps vlm-apply: unknown flag --%s\n", name.c_str());
            return kExitUsage;
        }
    }
    if (o.csv.empty() || o.responses_dir.empty() || o.out_csv.empty()) {
        std::fprintf(stderr, "svla-keysteps vlm-apply: --csv, --responses and --out are required\n");
        return kExitUsage;
    }
    auto r = apply_vlm_responses(o);
    if (!r.ok()) return fail(r.status());
    std::fprintf(stderr,
                 "svla-keysteps: %lld episodes: %lld filtered, %lld refused (kept unchanged), %lld without response; "
                 "%lld -> %lld rows in %s\n",
                 static_cast<long long>(r->episodes), static_cast<long long>(r->applied), static_cast<long long>(r->refused),
                 static_cast<long long>(r->no_response), static_cast<long long>(r->rows_in),
                 static_cast<long long>(r->rows_out), o.out_csv.c_str());
    if (r->refused) {
        std::fprintf(stderr, "svla-keysteps: %lld responses refused; reasons in %s\n", static_cast<long long>(r->refused),
                     (o.report.empty() ? o.out_csv + ".report.json" : o.report).c_str());
        return kExitRefused;
    }
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    Args a(argc, argv);
    const std::string first = a.peek();
    if (!a.more() || first == "-h" || first == "--help" || first == "help") {
        usage(a.more() ? stdout : stderr);
        return a.more() ? 0 : kExitUsage;
    }
    std::string cmd = a.next();
    if (cmd == "extract") return cmd_extract(a);
    if (cmd == "vlm-request") return cmd_vlm_request(a);
    if (cmd == "vlm-apply") return cmd_vlm_apply(a);
    if (cmd == "presets") return cmd_presets();
    std::fprintf(stderr, "svla-keysteps: unknown command '%s'\n", cmd.c_str());
    usage(stderr);
    return kExitUsage;
}
