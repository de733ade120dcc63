// llama.cpp beside svla: node-llama-cpp (pinned in tests/peers/package.json, installed there by
// tools/deps/install.sh test — its one install) with its prebuilt CPU build of llama.cpp, what a user
// would pick instead of svla. Never builds: getLlama({build: "never"}) fails when the prebuilt binary
// is missing or does not load, and this script exits 1 with its message. Used by svla-bench
// --llamacpp (tools/bench/llamacpp_bench.h) and tests/peers/llamacpp_peer_test.sh.
// SVLA_NODE_MODULES names another node_modules folder holding node-llama-cpp (development only).
//
//   node llamacpp_peer.mjs greedy --model F.gguf --tokens 1,403,... --steps N [--threads T]
//       prints {"ids": [...]}: the prompt, then greedy continuation until `steps` positions
//       (llama2.c's run counts: `steps` forward passes, so ids.length ≤ steps + 1), stopping early
//       at BOS as run.c does.
//   node llamacpp_peer.mjs bench --model F.gguf --threads T --prompt P --decode D [--repeats R]
//       prints {"prefill_seconds": …, "decode_seconds": …, …}: the best of R runs of a P-token
//       prefill (one batch of P) and of D greedy decode steps after it, in a context of P + D + 8.
import {existsSync} from "node:fs";
import {pathToFileURL} from "node:url";

const modules = process.env.SVLA_NODE_MODULES || new URL("../../tests/peers/node_modules", import.meta.url).pathname;
const entry = `${modules}/node-llama-cpp/dist/index.js`;
if (!existsSync(entry)) {
    process.stderr.write(`llamacpp_peer.mjs: node-llama-cpp is not installed (no ${entry}); run tools/deps/install.sh test\n`);
    process.exit(1);
}
const {getLlama, LlamaLogLevel} = await import(pathToFileURL(entry).href);

function parse(argv) {
    const a = {mode: argv[0], threads: 1, steps: 0, prompt: 0, decode: 0, repeats: 3};
    for (let i = 1; i < argv.length; i += 2) {
        const k = argv[i].replace(/^--/, ""), v = argv[i + 1];
        if (v === undefined) throw new Error(`--${k} needs a value`);
        if (k === "model") a.model = v;
        else if (k === "tokens") a.tokens = v.split(",").map(Number);
        else if (["threads", "steps", "prompt", "decode", "repeats"].includes(k)) a[k] = Number(v);
        else throw new Error(`unknown option --${k}`);
    }
    if (!a.model || !["greedy", "bench"].includes(a.mode))
        throw new Error("usage: llamacpp_peer.mjs greedy|bench --model F.gguf [options] (see the file's header)");
    return a;
}

const now = () => Number(process.hrtime.bigint()) / 1e9;

async function open(a, contextSize, batchSize) {
    const llama = await getLlama({gpu: false, build: "never", logLevel: LlamaLogLevel.error});
    const model = await llama.loadModel({modelPath: a.model, gpuLayers: 0, useMmap: true});
    const context = await model.createContext({contextSize, batchSize, threads: a.threads, sequences: 1, flashAttention: false});
    return {llama, model, context, sequence: context.getSequence()};
}

async function greedy(a) {
    const r = await open(a, Math.max(a.steps, a.tokens.length) + 8, 512);
    const ids = [...a.tokens];
    if (ids.length > a.steps) return {ids, build: r.llama.buildType};
    for await (const t of r.sequence.evaluate(a.tokens, {temperature: 0})) {
        if (t === 1) break;
        ids.push(t);
        if (ids.length > a.steps) break;
    }
    return {ids, build: r.llama.buildType};
}

async function bench(a) {
    const r = await open(a, a.prompt + a.decode + 8, Math.max(a.prompt, 1));
    const prompt = Array.from({length: a.prompt}, (_, i) => 3 + ((i * 7919) % 500));  // ids every vocab has
    let prefill = Infinity, decode = Infinity;
    for (let rep = 0; rep < a.repeats; rep++) {
        await r.sequence.clearHistory();
        const t0 = now();
        await r.sequence.evaluateWithoutGeneratingNewTokens(prompt);
        const t1 = now();
        prefill = Math.min(prefill, t1 - t0);
        let n = 0;
        const t2 = now();
        // evaluate() feeds one id, then each id it yields: D forward passes of one token each.
        for await (const _ of r.sequence.evaluate([prompt[0]], {temperature: 0})) {
            if (++n >= a.decode) break;
        }
        decode = Math.min(decode, now() - t2);
    }
    return {prefill_tokens: a.prompt, prefill_seconds: prefill, decode_tokens: a.decode, decode_seconds: decode,
            threads: a.threads, repeats: a.repeats, build: r.llama.buildType, runtime: "node-llama-cpp",
            llama_cpp_release: r.llama.llamaCppRelease, system_info: r.llama.systemInfo.trim()};
}

try {
    const a = parse(process.argv.slice(2));
    const out = a.mode === "greedy" ? await greedy(a) : await bench(a);
    process.stdout.write(JSON.stringify(out) + "\n");
    process.exit(0);
} catch (e) {
    process.stderr.write(`llamacpp_peer.mjs: ${e.message}\n`);
    process.exit(1);
}
