// svla-run's DDS side against an independent DDS implementation, Cyclone DDS 0.10 (C, types from
// Cyclone's idlc on the same hal/dds/svla_msgs.idl), in a private network namespace on loopback —
// the executive's topics, as a ROS 2 graph would see them:
//   1. Cyclone publishes real BridgeData JPEGs on rt/camera/front/image/compressed; the executive
//      (real time, simulated robot) steps its policy on them and publishes rt/joint_states,
//      rt/svla/action_chunk, rt/svla/executed_action and rt/svla/status (latched), which Cyclone
//      reads and checks; then Cyclone writes true on rt/svla/estop and the executive e-stops.
//   2. Remote inference: `svla-run --role policy-server` in another process serves the robot-side
//      executive's policy steps over rq/svla/infer_policyRequest / rr/svla/infer_policyReply; the
//      pair runs a simulated episode; then the server is killed and the robot finishes its chunk and
//      holds, reporting the missing server.
//   3. The same pair secured (DDS-Security, the PKI tools/dds-pki/make-pki.sh makes at test time):
//      an unsecured policy server is never matched by the secured robot; the secured one serves an
//      episode; an unauthenticated Cyclone participant's e-stops are not acted on, the operator's is.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <fstream>
#include <iterator>
#include <mutex>
#include <random>
#include <thread>
#include <vector>

#include "firmware/executive.h"
#include "firmware/telemetry.h"
#include "hal/dds/messages.h"
#include "hal/dds/names.h"
#include "tests/firmware/executive_world.h"
#include "tests/peers/dds_pki.h"
#include "tests/support/netns.h"

extern "C" {
#include <dds/dds.h>

#include "tests/peers/cyclone/svla_msgs.h"
}

extern char** environ;

namespace svla::test {
namespace {

using namespace std::chrono_literals;
using firmware::Event;
using firmware::EventKind;

std::vector<std::vector<std::uint8_t>> frames_of(const std::string& dir) {
    std::vector<std::vector<std::uint8_t>> frames;
    for (int t = 0; t < 10; ++t) {
        char name[32];
        std::snprintf(name, sizeof name, "/image_0_t%02d.jpg", t);
        std::ifstream f(dir + name, std::ios::binary);
        frames.emplace_back(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
    }
    return frames;
}

dds_entity_t cyclone_reader(dds_entity_t participant, const dds_topic_descriptor_t* desc, const char* name, bool transient_local) {
    const dds_entity_t topic = dds_create_topic(participant, desc, name, nullptr, nullptr);
    if (topic < 0) return topic;
    dds_qos_t* qos = dds_create_qos();
    dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
    dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 64);
    if (transient_local) dds_qset_durability(qos, DDS_DURABILITY_TRANSIENT_LOCAL);
    const dds_entity_t r = dds_create_reader(participant, topic, qos, nullptr);
    dds_delete_qos(qos);
    return r;
}

// Takes whatever is waiting on `reader` into `fn(sample)`; returns the count.
template <class T, class Fn>
int take_all(dds_entity_t reader, const dds_topic_descriptor_t* desc, Fn&& fn) {
    void* samples[1] = {dds_alloc(sizeof(T))};
    dds_sample_info_t info[1];
    int n = 0;
    while (dds_take(reader, samples, info, 1, 1) > 0) {
        if (!info[0].valid_data) continue;
        fn(*static_cast<const T*>(samples[0]));
        ++n;
    }
    dds_sample_free(samples[0], desc, DDS_FREE_ALL);
    return n;
}

TEST(ExecutiveDds, CycloneCamerasInExecutiveTopicsOutAndTheEstop) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    ExecutiveConfig c = sim_config();
    c.dds = true;
    c.estop_dds = true;
    c.joint_state_rate_hz = 50;
    c.status_period_s = 0.3;
    firmware::CameraConfig cam;
    cam.kind = firmware::CameraKind::kDds;
    cam.topic = hal::dds::kFrontCameraTopic;
    c.cameras.push_back(cam);
    std::vector<Event> events;
    std::mutex events_mutex;
    ExecutiveOptions o;
    o.quiet = true;
    o.on_event = [&](const Event& e) {
        std::lock_guard<std::mutex> l(events_mutex);
        events.push_back(e);
    };
    auto ex = Executive::create(c, std::move(o));
    ASSERT_TRUE(ex.ok()) << ex.message();

    // Cyclone: a camera writer and readers for every executive topic.
    const dds_entity_t cy = dds_create_participant(DDS_DOMAIN_DEFAULT, nullptr, nullptr);
    ASSERT_GT(cy, 0);
    const dds_entity_t joints = cyclone_reader(cy, &sensor_msgs_msg_dds__JointState__desc, hal::dds::kJointStatesTopic, false);
    const dds_entity_t chunks = cyclone_reader(cy, &svla_msgs_msg_dds__ActionChunk__desc, hal::dds::kActionChunkTopic, false);
    const dds_entity_t executed = cyclone_reader(cy, &svla_msgs_msg_dds__ExecutedAction__desc, hal::dds::kExecutedActionTopic, false);
    const dds_entity_t status = cyclone_reader(cy, &svla_msgs_msg_dds__ExecutiveStatus__desc, hal::dds::kExecutiveStatusTopic, true);
    ASSERT_GT(joints, 0);
    ASSERT_GT(chunks, 0);
    ASSERT_GT(executed, 0);
    ASSERT_GT(status, 0);
    const dds_entity_t image_topic =
        dds_create_topic(cy, &sensor_msgs_msg_dds__CompressedImage__desc, hal::dds::kFrontCameraTopic, nullptr, nullptr);
    dds_qos_t* be = dds_create_qos();
    dds_qset_reliability(be, DDS_RELIABILITY_BEST_EFFORT, 0);
    const dds_entity_t camera = dds_create_writer(cy, image_topic, be, nullptr);
    dds_delete_qos(be);
    ASSERT_GT(camera, 0);
    const dds_entity_t estop_topic = dds_create_topic(cy, &std_msgs_msg_dds__Bool__desc, hal::dds::kEstopTopic, nullptr, nullptr);
    dds_qos_t* rel = dds_create_qos();
    dds_qset_reliability(rel, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
    const dds_entity_t estop = dds_create_writer(cy, estop_topic, rel, nullptr);
    dds_delete_qos(rel);
    ASSERT_GT(estop, 0);

    ASSERT_TRUE((*ex)->boot().ok());
    std::thread runner([&] { (void)(*ex)->run(); });
    // Real camera frames at 10 Hz from Cyclone.
    const auto frames = frames_of(bridge_frames("ep04_put_carrot_on_plate_2"));
    std::atomic<bool> camera_stop{false};
    std::thread camera_thread([&] {
        for (int k = 0; !camera_stop.load(); ++k) {
            const auto& bytes = frames[k % frames.size()];
            sensor_msgs_msg_dds__CompressedImage_ m{};
            m.header_.stamp_.sec_ = k;
            std::snprintf(m.header_.frame_id_, sizeof m.header_.frame_id_, "front");  // bounded: char arrays
            std::snprintf(m.format_, sizeof m.format_, "jpeg");
            m.data_._length = m.data_._maximum = static_cast<uint32_t>(bytes.size());
            m.data_._buffer = const_cast<uint8_t*>(bytes.data());
            m.data_._release = false;
            dds_write(camera, &m);
            std::this_thread::sleep_for(100ms);
        }
    });

    int n_joints = 0, n_chunks = 0, n_executed = 0, n_status = 0, good_joints = 0, good_chunks = 0, good_executed = 0;
    bool saw_running = false;
    std::uint64_t max_chunk_id = 0;
    const auto until = std::chrono::steady_clock::now() + 25s;
    while (std::chrono::steady_clock::now() < until && !(n_executed >= 4 && n_chunks >= 2 && saw_running && n_joints >= 20)) {
        n_joints += take_all<sensor_msgs_msg_dds__JointState_>(joints, &sensor_msgs_msg_dds__JointState__desc, [&](const auto& m) {
            good_joints += m.name_._length == 7 && m.position_._length == 7 && std::strcmp(m.name_._buffer[0], "panda_joint1") == 0 &&
                           std::strcmp(m.header_.frame_id_, "panda_link0") == 0;
        });
        n_chunks += take_all<svla_msgs_msg_dds__ActionChunk_>(chunks, &svla_msgs_msg_dds__ActionChunk__desc, [&](const auto& m) {
            good_chunks += m.steps_ == 5 && m.dims_ == 7 && m.actions_._length == 35;
            max_chunk_id = std::max<std::uint64_t>(max_chunk_id, m.chunk_id_);
        });
        n_executed += take_all<svla_msgs_msg_dds__ExecutedAction_>(executed, &svla_msgs_msg_dds__ExecutedAction__desc, [&](const auto& m) {
            good_executed += m.chunk_id_ >= 1 && m.step_index_ < 2 && std::isfinite(m.q_command_[0]) && m.gripper_width_ >= 0;
        });
        n_status += take_all<svla_msgs_msg_dds__ExecutiveStatus_>(status, &svla_msgs_msg_dds__ExecutiveStatus__desc, [&](const auto& m) {
            saw_running |= std::strcmp(m.state_name_, "RUNNING") == 0 && m.control_cycles_ > 0;
        });
        std::this_thread::sleep_for(20ms);
    }
    // The e-stop from Cyclone.
    std_msgs_msg_dds__Bool_ stop{};
    stop.data_ = true;
    ASSERT_TRUE(wait_until([&] {
        dds_publication_matched_status_t st;
        dds_get_publication_matched_status(estop, &st);
        return st.current_count > 0;
    }, 5s));
    ASSERT_EQ(dds_write(estop, &stop), DDS_RETCODE_OK);
    const bool estopped = wait_until([&] { return (*ex)->controller().progress().state == ExecState::kEstop; }, 5s);
    camera_stop = true;
    camera_thread.join();
    (*ex)->request_stop();  // ESTOP is latched; the run ends on request
    runner.join();
    dds_delete(cy);
    std::printf("[ figures  ] Cyclone ↔ svla-run: %d joint states (%d well-formed), %d chunks (%d 5x7), %d executed actions (%d "
                "well-formed), %d status samples (RUNNING seen: %s), policy steps on DDS frames: %llu; e-stop from Cyclone: %s\n",
                n_joints, good_joints, n_chunks, good_chunks, n_executed, good_executed, n_status, saw_running ? "yes" : "no",
                (unsigned long long)(*ex)->worker().stats().steps, estopped ? "ESTOP" : "not seen");
    EXPECT_GE(n_joints, 20);
    EXPECT_EQ(good_joints, n_joints);
    EXPECT_GE(n_chunks, 2);
    EXPECT_EQ(good_chunks, n_chunks);
    EXPECT_GE(n_executed, 4);
    EXPECT_EQ(good_executed, n_executed);
    EXPECT_TRUE(saw_running);
    EXPECT_TRUE(estopped);
    EXPECT_GT((*ex)->cameras()->stats().frames[0], 5u);
    EXPECT_EQ((*ex)->exit_code(), 4);
}

TEST(ExecutiveDds, RemoteInferencePairRunsAnEpisodeThenTheServerGoes) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    // The server: svla-run --role policy-server, another process in this network namespace.
    const std::string run = bin_path("svla-run");
    const std::string server_config = repo_root() + "/firmware/config/policy-server.yaml";
    const std::string server_log = ::testing::TempDir() + "svla-policy-server.log";
    std::vector<std::string> args = {run, "--config", server_config};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, server_log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    pid_t server = 0;
    ASSERT_EQ(posix_spawn(&server, run.c_str(), &fa, nullptr, argv.data(), environ), 0);
    posix_spawn_file_actions_destroy(&fa);

    ExecutiveConfig c = sim_config();
    c.dds = true;
    c.backend = firmware::PolicyBackendKind::kRemote;
    c.remote_deadline_ms = 1000;
    c.remote_connect_ms = 15000;
    firmware::CameraConfig cam;
    cam.kind = firmware::CameraKind::kDirectory;
    cam.path = bridge_frames();
    cam.fps = 5;
    c.cameras.push_back(cam);
    std::vector<Event> events;
    std::mutex events_mutex;
    ExecutiveOptions o;
    o.quiet = true;
    o.on_event = [&](const Event& e) {
        std::lock_guard<std::mutex> l(events_mutex);
        events.push_back(e);
    };
    auto ex = Executive::create(c, std::move(o));  // waits for the server (remote_connect_ms)
    if (!ex.ok()) {
        kill(server, SIGKILL);
        waitpid(server, nullptr, 0);
        FAIL() << ex.message();
    }
    ASSERT_TRUE((*ex)->boot().ok());
    std::thread runner([&] { (void)(*ex)->run(); });
    const bool episode = wait_until([&] { return (*ex)->controller().progress().chunks_executed >= 5; }, 30s);
    const std::uint64_t remote_chunks = (*ex)->controller().progress().chunks_executed;
    // The server goes away.
    kill(server, SIGKILL);
    int status = 0;
    waitpid(server, &status, 0);
    // The control thread's and the worker's counters are theirs while they run: progress() and the
    // observer's events are what another thread may read.
    const bool held = wait_until([&] { return (*ex)->controller().progress().state == ExecState::kHold; }, 15s);
    const bool reported = wait_until([&] {
        std::lock_guard<std::mutex> l(events_mutex);
        for (const Event& e : events)
            if (e.kind == EventKind::kPolicyError) return true;
        return false;
    }, 15s);
    (*ex)->request_stop();
    runner.join();
    std::string policy_errors;
    {
        std::lock_guard<std::mutex> l(events_mutex);
        for (const Event& e : events)
            if (e.kind == EventKind::kPolicyError) policy_errors += std::string(e.text) + "\n";
    }
    const firmware::PolicyStats& ps = (*ex)->worker().stats();
    int roundtrip = -1;
    for (int i = 0; i < ps.n_stages; ++i)
        if (ps.stages[i] == firmware::Stage::kRoundtrip) roundtrip = i;
    std::printf("[ figures  ] remote inference over DDS: %llu chunks executed from the server (%llu steps, round trip p50 %.2f ms, "
                "max %.2f ms); server killed → HOLD: %s; robot reported: %s",
                (unsigned long long)remote_chunks, (unsigned long long)ps.steps, roundtrip >= 0 ? ps.stage_ms[roundtrip].percentile(0.5) : -1.0,
                roundtrip >= 0 ? ps.stage_ms[roundtrip].max() : -1.0, held ? "yes" : "no",
                policy_errors.empty() ? "(nothing)\n" : policy_errors.substr(0, policy_errors.find('\n') + 1).c_str());
    EXPECT_TRUE(episode) << "the remote pair did not run an episode; server log: " << server_log;
    EXPECT_GE(roundtrip, 0);
    EXPECT_TRUE(held) << firmware::exec_state_name((*ex)->controller().state());
    EXPECT_TRUE(reported);
    EXPECT_NE(policy_errors.find("remote policy"), std::string::npos) << policy_errors;
    EXPECT_EQ((*ex)->controller().filter().stats().quick_stops, 0) << "a missing server is not a HAL fault";
    EXPECT_EQ((*ex)->exit_code(), 0);
}

// A chunk the server's decode made by a fallback reaches the robot flagged (ActionChunk_.fallback_,
// fallback_reason_), so policy.on_fallback_chunk applies to remote chunks as to local ones: held by
// default. The server runs in this process (serve_policy over a scripted backend), as svla-run
// --role policy-server runs it.
TEST(ExecutiveDds, RemoteFallbackChunksAreHeldByDefault) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    ExecutiveConfig c = sim_config();
    c.dds = true;
    c.backend = firmware::PolicyBackendKind::kRemote;
    c.remote_deadline_ms = 1000;
    c.remote_connect_ms = 15000;
    firmware::CameraConfig cam;
    cam.kind = firmware::CameraKind::kDirectory;
    cam.path = bridge_frames();
    cam.fps = 5;
    c.cameras.push_back(cam);
    ASSERT_FALSE(c.execute_fallback_chunks) << "the default is hold";

    auto server_participant = hal::dds::Participant::create({.domain_id = c.dds_domain, .name = "policy-server"});
    ASSERT_TRUE(server_participant.ok()) << server_participant.message();
    std::atomic<bool> fallback{false}, stop{false};
    std::mt19937_64 rng(5);
    ScriptedBackend backend([&](const firmware::Observation&, ActionChunk* out) -> Status {
        gentle_chunk(rng, out);
        const bool fb = fallback.load();
        out->fallback = fb ? 0x5u : 0u;  // two flags
        std::snprintf(out->fallback_reason, sizeof out->fallback_reason, "%s", fb ? "no-eoa,truncated" : "");
        return Status();
    });
    std::FILE* server_out = std::fopen("/dev/null", "w");
    ASSERT_NE(server_out, nullptr);
    std::thread server([&] { (void)firmware::serve_policy(c, **server_participant, backend, stop, server_out); });
    auto stop_server = [&] {
        stop = true;
        server.join();
        std::fclose(server_out);
    };

    std::vector<Event> events;
    std::mutex events_mutex;
    ExecutiveOptions o;
    o.quiet = true;
    o.on_event = [&](const Event& e) {
        std::lock_guard<std::mutex> l(events_mutex);
        events.push_back(e);
    };
    auto ex = Executive::create(c, std::move(o));
    if (!ex.ok()) {
        stop_server();
        FAIL() << ex.message();
    }
    ASSERT_TRUE((*ex)->boot().ok());
    std::thread runner([&] { (void)(*ex)->run(); });
    // While the control thread runs, only what it publishes for other threads is read: progress()
    // (atomics) and its events (under events_mutex); ControlStats after it has stopped.
    const auto& ctl = (*ex)->controller();
    const auto fallback_refusals = [&] {
        std::lock_guard<std::mutex> l(events_mutex);
        return std::count_if(events.begin(), events.end(), [](const Event& e) {
            return e.kind == EventKind::kChunkRefused && std::strstr(e.text, "the policy's decode fell back") != nullptr;
        });
    };
    const bool running = wait_until([&] { return ctl.progress().chunks_executed >= 3; }, 30s);
    fallback = true;
    const bool refused = wait_until([&] { return fallback_refusals() >= 3; }, 30s);
    const bool held = wait_until([&] { return ctl.progress().state == ExecState::kHold; }, 15s);
    const std::uint64_t executed = ctl.progress().chunks_executed;
    const auto refused_before = fallback_refusals();
    const bool more_refused = wait_until([&] { return fallback_refusals() >= refused_before + 2; }, 15s);
    const std::uint64_t executed_after = ctl.progress().chunks_executed;
    (*ex)->request_stop();
    runner.join();
    const auto& cs = ctl.stats();
    const std::uint64_t fallback_executed = cs.fallback_executed;
    stop_server();
    std::string refusals;
    {
        std::lock_guard<std::mutex> l(events_mutex);
        for (const Event& e : events)
            if (e.kind == EventKind::kChunkRefused) refusals += std::string(e.text) + "\n";
    }
    std::printf("[ figures  ] remote fallback chunks: %llu executed before, %llu refused under on_fallback_chunk hold, HOLD: %s\n",
                (unsigned long long)executed, (unsigned long long)cs.refused_fallback, held ? "yes" : "no");
    EXPECT_TRUE(running) << "no remote chunk ran before the fallbacks";
    EXPECT_TRUE(refused && more_refused) << cs.refused_fallback << " refused";
    EXPECT_TRUE(held) << firmware::exec_state_name(ctl.state());
    EXPECT_EQ(executed_after, executed) << "a fallback chunk from the server was executed";
    EXPECT_EQ(fallback_executed, 0u);
    EXPECT_NE(refusals.find("no-eoa,truncated"), std::string::npos) << refusals;
    EXPECT_EQ((*ex)->controller().filter().stats().quick_stops, 0);
}

// svla-run --config <config> in another process (same network namespace), output to `log`.
pid_t spawn_svla_run(const std::string& config, const std::string& log) {
    const std::string run = bin_path("svla-run");
    std::vector<std::string> args = {run, "--config", config};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    pid_t pid = 0;
    if (posix_spawn(&pid, run.c_str(), &fa, nullptr, argv.data(), environ) != 0) pid = 0;
    posix_spawn_file_actions_destroy(&fa);
    return pid;
}

void stop_process(pid_t pid) {
    if (pid <= 0) return;
    kill(pid, SIGKILL);
    waitpid(pid, nullptr, 0);
}

// The shipped policy-server.yaml, with absolute paths, and optionally its node's dds.security block.
std::string write_server_config(const std::string& name, const std::string& pki) {
    const std::string path = ::testing::TempDir() + name;
    std::ofstream f(path);
    f << "role: policy-server\npolicy:\n  server_backend: replay\n  replay:\n    episodes: " << repo_root()
      << "/tests/data/bridge_v1_octo_debug/episodes.json\n    chunk_steps: 5\nmemory:\n  frame_kb: 256\ndds:\n  enabled: true\n";
    if (!pki.empty()) {
        const hal::dds::SecurityOptions s = pki_security(pki, "policy-server");
        f << "  security:\n    identity_ca: " << s.identity_ca << "\n    certificate: " << s.certificate << "\n    private_key: "
          << s.private_key << "\n    permissions_ca: " << s.permissions_ca << "\n    governance: " << s.governance
          << "\n    permissions: " << s.permissions << "\n";
    }
    return path;
}

TEST(ExecutiveDds, SecuredRemoteInferencePairRunsAnEpisodeAndIgnoresAnUnsecuredServer) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    SVLA_TEST_PKI(pki);
    ExecutiveConfig c = sim_config();
    c.dds = true;
    c.backend = firmware::PolicyBackendKind::kRemote;
    c.remote_deadline_ms = 1000;
    const hal::dds::SecurityOptions robot = pki_security(pki, "robot");
    c.dds_security = {robot.identity_ca, robot.certificate, robot.private_key, robot.permissions_ca, robot.governance, robot.permissions};
    firmware::CameraConfig cam;
    cam.kind = firmware::CameraKind::kDirectory;
    cam.path = bridge_frames();
    cam.fps = 5;
    c.cameras.push_back(cam);

    // An unsecured policy server on the same domain: the secured robot never matches it.
    const std::string rogue_log = ::testing::TempDir() + "rogue-server.log";
    const pid_t rogue = spawn_svla_run(write_server_config("rogue-server.yaml", ""), rogue_log);
    ASSERT_GT(rogue, 0);
    const bool rogue_serving = wait_until([&] {  // its replier exists before the robot starts looking
        std::ifstream f(rogue_log);
        return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()).find("policy server:") != std::string::npos;
    }, 10s);
    if (!rogue_serving) stop_process(rogue);
    ASSERT_TRUE(rogue_serving) << "the unsecured server did not start; log: " << rogue_log;
    c.remote_connect_ms = 2000;
    {
        ExecutiveOptions o;
        o.quiet = true;
        auto ex = Executive::create(c, std::move(o));
        stop_process(rogue);
        ASSERT_FALSE(ex.ok()) << "the secured robot matched an unsecured policy server";
        EXPECT_NE(std::string(ex.message()).find("no replier matched"), std::string::npos) << ex.message();
    }

    // The deployment's policy server.
    const std::string log = ::testing::TempDir() + "secured-server.log";
    const pid_t server = spawn_svla_run(write_server_config("secured-server.yaml", pki), log);
    ASSERT_GT(server, 0);
    c.remote_connect_ms = 15000;
    ExecutiveOptions o;
    o.quiet = true;
    auto ex = Executive::create(c, std::move(o));
    if (!ex.ok()) {
        stop_process(server);
        FAIL() << ex.message() << " (server log: " << log << ")";
    }
    ASSERT_TRUE((*ex)->boot().ok());
    std::thread runner([&] { (void)(*ex)->run(); });
    const bool episode = wait_until([&] { return (*ex)->controller().progress().chunks_executed >= 5; }, 30s);
    const std::uint64_t chunks = (*ex)->controller().progress().chunks_executed;
    (*ex)->request_stop();
    runner.join();
    stop_process(server);
    std::printf("[ figures  ] secured remote inference: %llu chunks executed from the secured server (%llu steps, %llu failures)\n",
                (unsigned long long)chunks, (unsigned long long)(*ex)->worker().stats().steps,
                (unsigned long long)(*ex)->worker().stats().failures);
    EXPECT_TRUE(episode) << "server log: " << log;
    EXPECT_EQ((*ex)->exit_code(), 0);
}

TEST(ExecutiveDds, SecuredExecutiveActsOnTheOperatorsEstopOnlyNotOnAnUnauthenticatedOne) {
    SVLA_REQUIRE_PRIVATE_NETWORK();
    SVLA_TEST_PKI(pki);
    ExecutiveConfig c = sim_config();
    c.dds = true;
    c.estop_dds = true;
    const hal::dds::SecurityOptions robot = pki_security(pki, "robot");
    c.dds_security = {robot.identity_ca, robot.certificate, robot.private_key, robot.permissions_ca, robot.governance, robot.permissions};
    ExecutiveOptions o;
    o.quiet = true;
    auto ex = Executive::create(c, std::move(o));
    ASSERT_TRUE(ex.ok()) << ex.message();
    ASSERT_TRUE((*ex)->boot().ok());
    std::thread runner([&] { (void)(*ex)->run(); });

    // Cyclone, unauthenticated, writes e-stops for 2 s.
    const dds_entity_t cy = dds_create_participant(DDS_DOMAIN_DEFAULT, nullptr, nullptr);
    ASSERT_GT(cy, 0);
    const dds_entity_t topic = dds_create_topic(cy, &std_msgs_msg_dds__Bool__desc, hal::dds::kEstopTopic, nullptr, nullptr);
    const dds_entity_t intruder = dds_create_writer(cy, topic, nullptr, nullptr);
    ASSERT_GT(intruder, 0);
    std_msgs_msg_dds__Bool_ stop{};
    stop.data_ = true;
    bool estopped_by_intruder = false;
    const auto until = std::chrono::steady_clock::now() + 2s;
    while (std::chrono::steady_clock::now() < until && !estopped_by_intruder) {
        dds_write(intruder, &stop);
        std::this_thread::sleep_for(20ms);
        estopped_by_intruder = (*ex)->controller().progress().state == ExecState::kEstop;
    }
    dds_delete(cy);
    // The operator's identity.
    hal::dds::ParticipantOptions po;
    po.name = "operator";
    po.security = pki_security(pki, "operator");
    auto op = hal::dds::Participant::create(po);
    ASSERT_TRUE(op.ok()) << op.message();
    auto estop = hal::dds::Publisher<hal::dds::BoolType>::create(**op, hal::dds::kEstopTopic);
    ASSERT_TRUE(estop.ok()) << estop.message();
    ASSERT_TRUE(wait_until([&] { return (*estop)->matched_readers() > 0; }, 10s));
    hal::dds::BoolMsg m;
    m.data_(true);
    const bool estopped = wait_until([&] {
        (void)(*estop)->write(m);
        std::this_thread::sleep_for(20ms);
        return (*ex)->controller().progress().state == ExecState::kEstop;
    }, 5s);
    (*ex)->request_stop();
    runner.join();
    std::printf("[ figures  ] secured executive: unauthenticated Cyclone e-stops acted on: %s; operator's e-stop: %s\n",
                estopped_by_intruder ? "YES" : "no", estopped ? "ESTOP" : "not seen");
    EXPECT_FALSE(estopped_by_intruder);
    EXPECT_TRUE(estopped);
}

}  // namespace
}  // namespace svla::test
