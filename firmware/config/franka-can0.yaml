# svla-run on a real arm: the CAN HAL on can0 with the node table and PDO mapping of
# hal/arm/config/franka_can0.yaml, a ROS 2 camera driver's compressed images over DDS, the local
# runtime Policy. Check the workspace box and the home pose against the real cell before the first
# run; the e-stop input is rt/svla/estop (std_msgs/Bool) and, here, the file below.
role: robot
robot: fr3
control:
  rate_hz: 250                # 4 ms: what one 1 Mbit/s bus carries (docs/hal.md §5a, bus load); 1 kHz is ~270 %
  chunk_execute: 2
  action_period_ms: 200
  realtime: true
  priority: 80
  cpu: 1
policy:
  backend: local
  model: /opt/svla/models/structvla-bridge.svm
  instruction: "put carrot on plate"
action:
  convention: from_model
hal:
  kind: can
  arm_config: ../../hal/arm/config/franka_can0.yaml
  interface: can0
cameras:
  - name: front
    source: dds
    topic: rt/camera/front/image/compressed
safety:
  workspace:
    min: [0.30, -0.30, 0.05]
    max: [0.70, 0.30, 0.60]
  chunk_max_age_ms: 800
  feedback_timeout_ms: 3
  estop_file: /run/svla/estop
dds:
  enabled: true
  # A real arm on DDS needs DDS-Security (docs/dds.md §6): make the deployment's PKI once with
  #   tools/dds-pki/make-pki.sh --out /etc/svla/pki --deployment lab1 --domain 0 --cameras front
  # and copy robot/ (with its key) to this computer only. Without this block svla-run refuses to
  # start, unless `insecure: true` is written here instead.
  security:
    identity_ca: /etc/svla/pki/ca/identity_ca.pem
    certificate: /etc/svla/pki/robot/cert.pem
    private_key: /etc/svla/pki/robot/key.pem
    permissions_ca: /etc/svla/pki/ca/permissions_ca.pem
    governance: /etc/svla/pki/governance.p7s
    permissions: /etc/svla/pki/robot/permissions.p7s
