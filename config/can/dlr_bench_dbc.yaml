name: dlr_bench_dbc
description: >
  config/can/dlr_bench.yaml with its frame layout (IDs, DLCs, signals, scaling) taken from
  dlr_bench.dbc. What the DBC cannot say stays here: which side sends each frame and when,
  the enable handshake, the faults and the heartbeat timeout.
dbc: dlr_bench.dbc
bitrate: 1000000
heartbeat_timeout_ms: 300
frames:
  sync:             {sender: host, trigger: cycle}
  motor_torque_cmd: {sender: host, trigger: cycle}
  control:          {sender: host, trigger: event}
  motor_state:      {sender: device, trigger: sync}
  link_state:       {sender: device, trigger: sync}
  joint_torque:     {sender: device, trigger: sync}
  heartbeat:        {sender: device, trigger: periodic, period_ms: 100}
handshake:
  enable:
    - set: {control.command: 1}
      expect: {joint_torque.status: 2}
      timeout_ms: 200
  disable:
    - set: {control.command: 0}
      expect: {joint_torque.status: 0}
      timeout_ms: 200
faults:
  - {name: joint fault word, field: joint_torque.fault, mask: 0xFFFF, value: 0, invert: true}
  - {name: joint reports the fault state, field: joint_torque.status, value: 3}
