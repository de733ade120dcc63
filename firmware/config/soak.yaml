# svla-run soak (make soak, tools/soak/soak.py): the demo configuration (demo.yaml) with one
# departure, chunk_max_age_ms 5000 instead of 1500: the soak runs the synthetic StructVLA-architecture
# model on whatever host runs it, where a policy step takes 1 s alone and several seconds on a loaded
# shared host; with 1500 ms every chunk of a busy host would be refused as stale and the soak would
# measure the host, not svla. Its policy_late fault still makes chunks stale (late_ms = chunk_max_age_ms
# + 500). Everything else is demo.yaml's.
# Every key is documented in docs/executive.md. Relative paths are relative to this file.
role: robot
robot: panda                  # limits profile: panda or fr3
duration_s: 20

control:
  rate_hz: 1000               # servo rate; the HAL's SYNC period follows it
  chunk_execute: 2            # k: execute the first 2 actions of each chunk (the paper's deployment)
  action_period_ms: 200       # one action per 200 ms: BridgeData's 5 Hz
  realtime: true              # SCHED_FIFO + mlockall when permitted (warns when not)
  priority: 80
  homing_speed: 0.3
  home_on_start: true
  home: [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]   # the ready pose

policy:
  backend: replay             # replay | local | remote (run-demo.sh passes --model for local)
  instruction: "put carrot on plate"
  replay:
    episodes: ../../tests/data/bridge_v1_octo_debug/episodes.json
    episode: -1               # every episode in turn
    chunk_steps: 5            # K = 5, as StructVLA's Bridge setting

action:
  convention: bridge          # Δxyz [m], Δrpy [rad], gripper 1 = open
  max_translation: 0.05
  max_rotation: 0.35

memory:
  frame_kb: 256

hal:
  kind: sim
  sim_start: [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]
  sim_gripper_width: 0.08

cameras:
  - name: front
    source: directory
    path: ../../tests/data/bridge_v1_octo_debug/frames/ep17_put_carrot_on_plate_6
    fps: 5
    loop: true

safety:
  workspace:
    min: [0.20, -0.35, 0.10]
    max: [0.75, 0.35, 0.70]
  chunk_max_age_ms: 5000            # demo.yaml: 1500 (see the top of this file)
  feedback_timeout_ms: 3
  camera_timeout_ms: 1000

dds:
  enabled: false

observability:
  trace_every: 10             # one trace row per 10 ms
  status_period_s: 1.0
