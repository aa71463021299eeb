# ROS params file for the robot PC: a 7-joint arm of joint modules on one CAN FD bus
# (node IDs 1..7) and both controllers in one process (the composed deployment) at 1 kHz.
# The dlr_arm_fd frames (one 32-byte command with every joint's torque, which doubles as
# the sync, and a 24-byte state per joint) take 726 us per cycle at 1 Mbit/s arbitration
# and 5 Mbit/s data (worst-case stuffing): 73 % of the bus at 1 kHz, the states inside a
# receive window of 0.8 periods
# (`python3 -m svea_control.hal.bus_load dlr_arm_fd --rate 1000 --joints 7 --rx-budget 0.8`).
#   sudo ip link set can0 up type can bitrate 1000000 dbitrate 5000000 fd on restart-ms 100
#   sudo ip link set can0 txqueuelen 1000
#   ros2 run svea_control control_node --ros-args --params-file config/ros/robot_arm_canfd.yaml
#   ros2 lifecycle set /svea/hardware activate      # every joint's enable handshake; or ~/enable
# One joint's fault (silent, implausible, a device fault, no heartbeat) latches every joint
# to zero torque and is named on /diagnostics. The node never enables the motors by itself.
# Config names resolve under share/svea_control/config; keys are /**/<node>.
/**/control_node:
  ros__parameters:
    joint: can
    impedance: in_process
/**/hardware:
  ros__parameters:
    interface: socketcan
    channel: can0
    bitrate: 1000000
    profile_file: dlr_arm_fd
    node_ids: [1, 2, 3, 4, 5, 6, 7]
    system_file: lwr7
    rate_hz: 1000.0
    rx_budget: 0.8          # the seven states take 726 us of the 1 ms period on the wire
    rt_priority: 80         # SCHED_FIFO for the cycle thread (needs root or an rtprio limit)
    cpu_affinity: [1]
/**/torque_controller:
  ros__parameters:
    system_file: lwr7
    controller_file: sim_svea_tc_df_1khz
/**/impedance_controller:
  ros__parameters:
    system_file: lwr7
    controller_file: sim_svea_tc_df_1khz
    q_d: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
