# svla-run --role policy-server: serve policy steps over DDS request/reply (/svla/infer_policy) on
# the GPU / inference computer. Give --model FILE.svm to serve the local runtime Policy; without a
# model it serves the replay backend (recorded BridgeData actions) — for bring-up of the link.
role: policy-server
policy:
  server_backend: replay
  replay:
    episodes: ../../tests/data/bridge_v1_octo_debug/episodes.json
    chunk_steps: 5
  remote:
    service: svla/infer_policy
memory:
  frame_kb: 256
dds:
  enabled: true
  domain: 0
