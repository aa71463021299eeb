name: dlr_arm_fd
description: >
  An arm of DLR-LWR-type joint modules (values are link side) on one CAN FD bus at 1 Mbit/s
  arbitration and 5 Mbit/s data, up to seven joints at node IDs 1..7. Each control cycle the
  host sends one `motor_torque_cmd` for all joints (node n's torque at bytes 4(n-1)..4n-1),
  which doubles as the sync: on it every joint samples its sensors, answers with its `state`
  frame (ID 0x180 + node) and applies its torque from then on (so the answer to a state goes
  out at the next tick). Each joint's counter echoes the command's. Enabling is per joint, the
  handshake of dlr_bench on `control` (0x110 + node) / `state.status`; `heartbeat` (0x700 +
  node) every 100 ms. Seven joints take about 730 us of a cycle on the wire, so 1 kHz needs a
  receive window of 0.8 of the period (rx_budget 0.8). The byte layout is ours (this
  repository's virtual joint implements it); check it against your modules' firmware
  documentation before use. Bring the interface up for FD:
  `sudo ip link set can0 up type can bitrate 1000000 dbitrate 5000000 fd on`.
bitrate: 1000000
data_bitrate: 5000000
byte_order: little
heartbeat_timeout_ms: 300
node_id: 1
frames:
  motor_torque_cmd:
    id: 0x100
    sender: host
    trigger: cycle
    sync: true
    shared: true
    fd: true
    dlc: 32
    fields:
      tau_m:   {start: 0, stride: 4, type: int32, scale: 1.0e-4, unit: Nm}   # node n at 4 (n - 1)
      counter: {start: 28, type: uint8}
  control:
    id: 0x111
    sender: host
    trigger: event
    dlc: 1
    fields:
      command: {start: 0, type: uint8}                               # 0 disable, 1 enable, 2 clear fault
  state:
    id: 0x181
    sender: device
    trigger: sync
    fd: true
    dlc: 24
    fields:
      theta:    {start: 0, type: int32, scale: 4.84813681109536e-7, unit: rad}   # 0.1 arcsec
      thetadot: {start: 4, type: int32, scale: 1.0e-6, unit: rad/s}
      q:        {start: 8, type: int32, scale: 4.84813681109536e-7, unit: rad}   # 0.1 arcsec
      qdot:     {start: 12, type: int32, scale: 1.0e-6, unit: rad/s}
      tau_j:    {start: 16, type: int32, scale: 1.0e-4, unit: Nm}
      status:   {start: 20, type: uint8}                             # 0 disabled, 1 ready, 2 enabled, 3 fault
      fault:    {start: 21, type: uint16}                            # bit field, 0 = none
      counter:  {start: 23, type: uint8}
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
      expect: {state.status: 2}
      timeout_ms: 200
  disable:
    - set: {control.command: 0}
      expect: {state.status: 0}
      timeout_ms: 200
faults:
  - {name: joint fault word, field: state.fault, mask: 0xFFFF, value: 0, invert: true}
  - {name: joint reports the fault state, field: state.status, value: 3}
