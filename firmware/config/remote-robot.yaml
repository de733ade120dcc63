# svla-run on the robot with remote inference: frames go to a policy server over DDS
# (svla-run --role policy-server, firmware/config/policy-server.yaml) and chunks come back before a
# deadline; a late or missing reply is a missed step, and the chunk watchdog holds the arm.
role: robot
robot: panda
duration_s: 20
control:
  chunk_execute: 2
  action_period_ms: 200
policy:
  backend: remote
  instruction: "put carrot on plate"
  remote:
    service: svla/infer_policy
    deadline_ms: 500
    connect_ms: 10000
action:
  convention: bridge
hal:
  kind: sim
cameras:
  - name: front
    source: directory
    path: ../../tests/data/bridge_v1_octo_debug/frames/ep17_put_carrot_on_plate_6
    fps: 5
safety:
  chunk_max_age_ms: 1500
dds:
  enabled: true
  domain: 0
