# svla HAL: a Franka arm of 7 CiA 402 joint drives (nodes 1-7) and the Franka Hand (node 8) on one CAN
# bus, for the simulated robot (hal/sim). The same keys drive a real bus; see franka_can0.yaml and
# docs/hal.md. Every key is optional except the joints; missing keys keep the built-in defaults
# (hal/arm/can_arm_config.cpp default_franka_config), which these values spell out.
bus:
  interface: sim0
  bitrate: 0              # 0: the simulated wire takes no time (no bus-load check); see franka_can0.yaml
  fd: false
sync:
  period_us: 1000         # 1 kHz, as FCI; also written to each drive as 0x60C2 and 0x1006
  feedback_deadline_us: 700
  max_missed_cycles: 3
sdo_timeout_ms: 50
boot_timeout_ms: 2000
enable_timeout_ms: 500
heartbeat:
  producer_ms: 10         # written to each drive's 0x1017
  consumer_ms: 35         # the master declares a node lost after this
quick_stop_option_code: 6 # 0x605A: quick stop ramp, then stay in Quick stop active
pdo:
  rpdo:
    - number: 1
      transmission_type: 1          # applied on every SYNC
      map: ["0x6040:00/16", "0x607A:00/32"]   # controlword, target position
  tpdo:
    - number: 1
      transmission_type: 1          # sent after every SYNC
      map: ["0x6041:00/16", "0x6064:00/32"]   # statusword, position actual value
    - number: 2
      transmission_type: 1
      map: ["0x606C:00/32", "0x6077:00/16"]   # velocity actual value, torque actual value
joints:
  # counts_per_rad = 2^20 / (2*pi): a 20-bit absolute encoder on each joint's output.
  - {name: joint1, node_id: 1, counts_per_rad: 166886.0536, rated_torque_nm: 87, following_error_window_rad: 0.05, following_error_timeout_ms: 10}
  - {name: joint2, node_id: 2, counts_per_rad: 166886.0536, rated_torque_nm: 87, following_error_window_rad: 0.05, following_error_timeout_ms: 10}
  - {name: joint3, node_id: 3, counts_per_rad: 166886.0536, rated_torque_nm: 87, following_error_window_rad: 0.05, following_error_timeout_ms: 10}
  - {name: joint4, node_id: 4, counts_per_rad: 166886.0536, rated_torque_nm: 87, following_error_window_rad: 0.05, following_error_timeout_ms: 10}
  - {name: joint5, node_id: 5, counts_per_rad: 166886.0536, rated_torque_nm: 12, following_error_window_rad: 0.05, following_error_timeout_ms: 10}
  - {name: joint6, node_id: 6, counts_per_rad: 166886.0536, rated_torque_nm: 12, following_error_window_rad: 0.05, following_error_timeout_ms: 10}
  - {name: joint7, node_id: 7, counts_per_rad: 166886.0536, rated_torque_nm: 12, following_error_window_rad: 0.05, following_error_timeout_ms: 10}
gripper:
  name: gripper
  node_id: 8
  counts_per_m: 1000000   # 1 count = 1 um
  max_width_m: 0.08       # Franka Hand: 0 .. 0.08 m
  max_speed_m_s: 0.2
  following_error_window_m: 0.005
