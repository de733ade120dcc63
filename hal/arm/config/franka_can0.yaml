# svla HAL: the same arm on a real classic-CAN bus at 1 Mbit/s (SocketCAN can0). Run the bring-up
# against it with:   build/bin/svla-can-bringup --config hal/arm/config/franka_can0.yaml
#
# Why 4 ms and not 1 ms: one cycle carries a SYNC, an RPDO per node and two TPDOs per node, 6 bytes
# each, about 112 bits per frame with worst-case bit stuffing: 8 nodes x 3 frames x 112 + SYNC is
# ~2.7 kbit, 270 % of a 1 Mbit/s bus at 1 kHz. At 4 ms it is ~73 %; the configuration check refuses
# anything above 80 % (kMaxBusLoad). For 1 kHz, split the joints over several buses or use CAN FD.
bus:
  interface: can0
  bitrate: 1000000
  fd: false
sync:
  period_us: 4000
  feedback_deadline_us: 3000
  max_missed_cycles: 3
sdo_timeout_ms: 100
boot_timeout_ms: 5000
enable_timeout_ms: 1000
heartbeat:
  producer_ms: 20
  consumer_ms: 60
quick_stop_option_code: 6
pdo:
  rpdo:
    - {number: 1, transmission_type: 1, map: ["0x6040:00/16", "0x607A:00/32"]}
  tpdo:
    - {number: 1, transmission_type: 1, map: ["0x6041:00/16", "0x6064:00/32"]}
    - {number: 2, transmission_type: 1, map: ["0x606C:00/32", "0x6077:00/16"]}
joints:
  # Replace counts_per_rad with your drives' scale: encoder counts per revolution of the joint
  # output (after the gear), divided by 2*pi. Or give encoder_counts_per_rev and gear_ratio.
  - {name: joint1, node_id: 1, encoder_counts_per_rev: 1048576, gear_ratio: 1, rated_torque_nm: 87}
  - {name: joint2, node_id: 2, encoder_counts_per_rev: 1048576, gear_ratio: 1, rated_torque_nm: 87}
  - {name: joint3, node_id: 3, encoder_counts_per_rev: 1048576, gear_ratio: 1, rated_torque_nm: 87}
  - {name: joint4, node_id: 4, encoder_counts_per_rev: 1048576, gear_ratio: 1, rated_torque_nm: 87}
  - {name: joint5, node_id: 5, encoder_counts_per_rev: 1048576, gear_ratio: 1, rated_torque_nm: 12}
  - {name: joint6, node_id: 6, encoder_counts_per_rev: 1048576, gear_ratio: 1, rated_torque_nm: 12}
  - {name: joint7, node_id: 7, encoder_counts_per_rev: 1048576, gear_ratio: 1, rated_torque_nm: 12}
gripper:
  node_id: 8
  counts_per_m: 1000000
  max_width_m: 0.08
  max_speed_m_s: 0.2
