name: cia402_cst
description: >
  A starting point for an off-the-shelf CiA 402 drive in cyclic synchronous torque (CST,
  mode of operation 10) on CANopen, node ID 1, with a second (link-side) encoder and a
  joint torque sensor mapped into manufacturer TPDOs. The host sends SYNC (0x080) and RPDO1
  (controlword 0x6040, target torque 0x6071 in per mille of the rated torque 0x6076, here
  100 Nm); after SYNC the drive sends TPDO1 (statusword 0x6041, position actual 0x6064),
  TPDO2 (velocity actual 0x606C, torque actual 0x6077), TPDO3 (second position sensor) and
  TPDO4 (analog joint torque input). Enabling follows the CiA 402 state machine: shutdown
  (0x06) -> switch on (0x07) -> enable operation (0x0F), checked on the statusword. The PDO
  mapping itself is configured over SDO by the drive's own tool; match the scales to your
  encoder resolution (here 2^19 counts per motor turn, 1:100 gear, link-side SI units).
bitrate: 1000000
byte_order: little
heartbeat_timeout_ms: 300
frames:
  sync:
    id: 0x080
    sender: host
    trigger: cycle
    dlc: 0
  rpdo1:
    id: 0x201
    sender: host
    trigger: cycle
    dlc: 4
    fields:
      controlword: {start: 0, type: uint16}
      tau_m:       {start: 2, type: int16, scale: 0.1, unit: Nm}       # per mille of 100 Nm rated
  tpdo1:
    id: 0x181
    sender: device
    trigger: sync
    dlc: 6
    fields:
      statusword: {start: 0, type: uint16}
      theta:      {start: 2, type: int32, scale: 1.1984224905356572e-07, unit: rad}   # 2*pi / 2^19 / 100
  tpdo2:
    id: 0x281
    sender: device
    trigger: sync
    dlc: 6
    fields:
      thetadot:   {start: 0, type: int32, scale: 1.0e-6, unit: rad/s}
      tau_m_actual: {start: 4, type: int16, scale: 0.1, unit: Nm}
  tpdo3:
    id: 0x381
    sender: device
    trigger: sync
    dlc: 8
    fields:
      q:    {start: 0, type: int32, scale: 1.1984224905356572e-07, unit: rad}
      qdot: {start: 4, type: int32, scale: 1.0e-6, unit: rad/s}
  tpdo4:
    id: 0x481
    sender: device
    trigger: sync
    dlc: 4
    fields:
      tau_j: {start: 0, type: int32, scale: 1.0e-4, unit: Nm}
  heartbeat:
    id: 0x701
    sender: device
    trigger: periodic
    period_ms: 100
    dlc: 1
    fields:
      nmt_state: {start: 0, type: uint8}                                 # 0x05 operational
handshake:
  enable:
    - set: {rpdo1.controlword: 0x06}
      expect: {tpdo1.statusword: {mask: 0x006F, value: 0x0021}}          # ready to switch on
      timeout_ms: 200
    - set: {rpdo1.controlword: 0x07}
      expect: {tpdo1.statusword: {mask: 0x006F, value: 0x0023}}          # switched on
      timeout_ms: 200
    - set: {rpdo1.controlword: 0x0F}
      expect: {tpdo1.statusword: {mask: 0x006F, value: 0x0027}}          # operation enabled
      timeout_ms: 200
  disable:
    - set: {rpdo1.controlword: 0x06}
      expect: {tpdo1.statusword: {mask: 0x006F, value: 0x0021}}
      timeout_ms: 200
faults:
  - {name: drive fault (statusword bit 3), field: tpdo1.statusword, mask: 0x0008, value: 0x0008}
