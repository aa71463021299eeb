# ROS params file for the robot PC: a CiA 402 drive in cyclic synchronous torque (mode 10)
# and both controllers in one process (the composed deployment) at 1 kHz. Before its first
# cycle the hardware node brings the drive up from its EDS (cia402_cst's canopen.eds: NMT,
# SDO checks and settings, PDO mapping read back, NMT start; docs/hardware.md); a failed
# step is a fault naming it. The cia402_cst frames (SYNC, RPDO1, four TPDOs) take 610 bits
# per cycle on a 1 Mbit/s bus: 61 % at 1 kHz, at most 1.2 kHz with rx_budget 0.6
# (`python3 -m svea_control.hal.bus_load cia402_cst --rate 1000`).
#   sudo ip link set can0 up type can bitrate 1000000 restart-ms 100
#   sudo ip link set can0 txqueuelen 1000
#   ros2 run svea_control control_node --ros-args --params-file config/ros/robot_cia402.yaml
#   ros2 service call /svea/hardware/enable std_srvs/srv/Trigger   # the CiA 402 state machine to OPERATION ENABLED
#   ros2 service call /svea/hardware/reset std_srvs/srv/Trigger    # fault reset after a drive fault
# Point the profile's canopen.eds at your drive's EDS and check its manufacturer objects
# (link encoder, torque sensor). The node never enables the motor by itself. Config names
# resolve under share/svea_control/config; keys are /**/<node>.
/**/control_node:
  ros__parameters:
    joint: can
    impedance: in_process   # topic: the impedance node runs in its own process (split)
/**/hardware:
  ros__parameters:
    interface: socketcan
    channel: can0
    bitrate: 1000000
    profile_file: cia402_cst
    system_file: table2_svea
    rate_hz: 1000.0
    rt_priority: 80         # SCHED_FIFO for the cycle thread (needs root or an rtprio limit)
    cpu_affinity: [1]
/**/torque_controller:
  ros__parameters:
    system_file: table2_svea
    controller_file: table3_svea
/**/impedance_controller:
  ros__parameters:
    system_file: table2_svea
    controller_file: table3_svea
    q_d: [0.0]
