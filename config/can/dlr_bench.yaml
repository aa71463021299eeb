name: dlr_bench
description: >
  The elastic-joint test bench (DLR-LWR joint module, 1:100 gear; values are link side).
  Each control cycle the host sends `sync` then `motor_torque_cmd`; on sync the joint
  samples its sensors and answers with `motor_state`, `link_state` and `joint_torque`, the
  last carrying the status and a counter that echoes the command's. Enabling is a
  handshake on `control` / `status`. The joint sends `heartbeat` every 100 ms.
  The byte layout here is ours (this repository's virtual joint implements it); check it
  against your module's firmware documentation before use.
bitrate: 1000000
byte_order: little
heartbeat_timeout_ms: 300
frames:
  sync:
    id: 0x080
    sender: host
    trigger: cycle
    dlc: 0
  motor_torque_cmd:
    id: 0x101
    sender: host
    trigger: cycle
    dlc: 5
    fields:
      tau_m:   {start: 0, type: int32, scale: 1.0e-4, unit: Nm}     # +-214 kNm range, 0.1 mNm steps
      counter: {start: 4, type: uint8}
  control:
    id: 0x111
    sender: host
    trigger: event
    dlc: 1
    fields:
      command: {start: 0, type: uint8}                               # 0 disable, 1 enable, 2 clear fault
  motor_state:
    id: 0x181
    sender: device
    trigger: sync
    dlc: 8
    fields:
      theta:    {start: 0, type: int32, scale: 4.84813681109536e-7, unit: rad}   # 0.1 arcsec
      thetadot: {start: 4, type: int32, scale: 1.0e-6, unit: rad/s}
  link_state:
    id: 0x182
    sender: device
    trigger: sync
    dlc: 8
    fields:
      q:    {start: 0, type: int32, scale: 4.84813681109536e-7, unit: rad}       # 0.1 arcsec
      qdot: {start: 4, type: int32, scale: 1.0e-6, unit: rad/s}
  joint_torque:
    id: 0x183
    sender: device
    trigger: sync
    dlc: 8
    fields:
      tau_j:   {start: 0, type: int32, scale: 1.0e-4, unit: Nm}
      status:  {start: 4, type: uint8}                               # 0 disabled, 1 ready, 2 enabled, 3 fault
      fault:   {start: 5, type: uint16}                              # bit field, 0 = none
      counter: {start: 7, type: uint8}
  heartbeat:
    id: 0x701
    sender: device
    trigger: periodic
    period_ms: 100
    dlc: 1
    fields:
      status: {start: 0, type: uint8}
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
