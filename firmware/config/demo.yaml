# svla-run demo (make demo): the closed loop on the simulated HAL — 7 simulated CiA 402 joint drives
# and the Franka Hand on a SimBus, driven through the real CANopen master — with camera frames
# replayed from real BridgeData (tests/data/bridge_v1_octo_debug) and a policy. tools/demo/run-demo.sh
# runs it with svla's trained miniature StructVLA (--model build/models/mini-bridge.svm) and, when a
# stage-1 planner image exists, the planner worker (--planner-model, --foresight-dir); `run-demo.sh
# --replay` keeps the replay backend below (the recorded BridgeData actions).
# Every key is documented in docs/executive.md. Relative paths are relative to this file.
role: robot
robot: panda                  # limits profile: panda or fr3
duration_s: 20

control:
  rate_hz: 1000               # servo rate; the HAL's SYNC period follows it
  # chunk_execute and policy.stepping are left to their defaults, as the reference evaluates: with the
  # model (local backend) k comes from the image's profile — bridge: all K = 5, as the Bridge wrapper's
  # eval loop runs the whole chunk — and stepping is sync (observe → step → execute k → observe).
  # The replay fallback (no model) plays recorded actions, k = svla's default 2 (docs/executive.md).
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
    # One recorded frame per policy step, in order (docs/executive.md, cameras[].advance): the episode
    # as the mini model saw it in training and in its parity test; after its last frame the camera
    # reports the end of the list and the policy stops stepping (the arm holds).
    advance: step
    loop: false

safety:
  workspace:
    min: [0.20, -0.35, 0.10]
    max: [0.75, 0.35, 0.70]
  chunk_max_age_ms: 1500
  feedback_timeout_ms: 3
  camera_timeout_ms: 1000

planner:                      # the planner worker (docs/planner.md §3a); run-demo.sh turns it on
  enabled: false              # with --planner-model when the mini model has a stage-1 planner image
  frames: 1                   # one structured frame foreseen per plan (the mini planner's "1*h*w")
  every_s: 2                  # at most one plan per 2 s: several in a 20 s demo
  context_frames: 1           # inference_vision.py's --context_frames default: the newest frame

dds:
  enabled: false

observability:
  trace_every: 10             # one trace row per 10 ms
  status_period_s: 1.0
