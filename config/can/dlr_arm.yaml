name: dlr_arm
description: >
  An arm of DLR-LWR-type joint modules on one classic CAN bus at 1 Mbit/s, one node ID per
  joint (1..15): the frames of dlr_bench at CANopen-style IDs, function code + node ID
  (command 0x100, control 0x110, motor_state 0x180, link_state 0x280, joint_torque 0x380,
  heartbeat 0x700, each + node), and one broadcast `sync` for all joints. Each cycle the
  host sends the sync, then each joint's command as soon as it answers that joint's state.
  Seven joints take about 3.6 ms of a cycle on the wire (at most about 200 Hz), two about
  1.1 ms (500 Hz fits); an arm at 1 kHz needs CAN FD (dlr_arm_fd). The byte layout is ours (this repository's virtual joint
  implements it); check it against your modules' firmware documentation before use.
node_id: 1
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
    id: 0x281
    sender: device
    trigger: sync
    dlc: 8
    fields:
      q:    {start: 0, type: int32, scale: 4.84813681109536e-7, unit: rad}       # 0.1 arcsec
      qdot: {start: 4, type: int32, scale: 1.0e-6, unit: rad/s}
  joint_torque:
    id: 0x381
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
