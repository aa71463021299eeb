name: cia402_cst
description: >
  An off-the-shelf CiA 402 drive in cyclic synchronous torque (CST, mode of operation 10) on
  CANopen, node ID 1, with a second (link-side) encoder and a joint torque sensor as
  manufacturer objects. Before the cycle starts the host brings the drive up from its EDS
  through the canopen library: NMT reset and boot-up, SDO checks and settings (device type
  402, mode 10 supported and set, the interpolation period, the torque limit 0x6072, the
  rated torque 0x6076 and the encoder scales against the fields' scales here, the heartbeat),
  the PDO mapping below written and read back, NMT start. In the cycle the host sends SYNC
  (0x080) and RPDO1 (controlword 0x6040, target torque 0x6071 in per mille of the rated
  torque, here 100 Nm); after SYNC the drive sends TPDO1 (statusword 0x6041, position actual
  0x6064), TPDO2 (velocity actual 0x606C, torque actual 0x6077), TPDO3 (link encoder) and
  TPDO4 (joint torque sensor). Enabling, disabling and fault reset follow the CiA 402 state
  machine over the cyclic controlword. The EDS here is svea's virtual drive; for a real drive
  point eds at its vendor's file and match the vendor objects and scales.
canopen:
  node_id: 1
  eds: eds/svea_virtual_cst.eds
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
      controlword: {start: 0, type: uint16, object: 0x6040}
      tau_m:       {start: 2, type: int16, scale: 0.1, unit: Nm, object: 0x6071}       # per mille of 100 Nm rated
  tpdo1:
    id: 0x181
    sender: device
    trigger: sync
    dlc: 6
    fields:
      statusword: {start: 0, type: uint16, object: 0x6041}
      theta:      {start: 2, type: int32, scale: 1.1984224905356572e-07, unit: rad, object: 0x6064}   # 2*pi / 2^19 / 100
  tpdo2:
    id: 0x281
    sender: device
    trigger: sync
    dlc: 6
    fields:
      thetadot:   {start: 0, type: int32, scale: 1.0e-6, unit: rad/s, object: 0x606C}
      tau_m_actual: {start: 4, type: int16, scale: 0.1, unit: Nm, object: 0x6077}
  tpdo3:
    id: 0x381
    sender: device
    trigger: sync
    dlc: 8
    fields:
      q:    {start: 0, type: int32, scale: 1.1984224905356572e-07, unit: rad, object: 0x2010}
      qdot: {start: 4, type: int32, scale: 1.0e-6, unit: rad/s, object: 0x2011}
  tpdo4:
    id: 0x481
    sender: device
    trigger: sync
    dlc: 4
    fields:
      tau_j: {start: 0, type: int32, scale: 1.0e-4, unit: Nm, object: 0x2012}
  heartbeat:
    id: 0x701
    sender: device
    trigger: periodic
    period_ms: 100
    dlc: 1
    fields:
      nmt_state: {start: 0, type: uint8}                                 # 0x05 operational, 0x7F pre-operational
faults:
  - {name: drive fault (statusword bit 3), field: tpdo1.statusword, mask: 0x0008, value: 0x0008}
  - {name: drive left NMT operational (heartbeat), field: heartbeat.nmt_state, value: 0x05, invert: true}
