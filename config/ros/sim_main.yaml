# ROS params file for the simulated stack running the main scenario (Sec. V-B), in one
# process (the composed deployment: the plant and both controllers in one cycle):
#   ros2 run svea_control control_node --ros-args --params-file config/ros/sim_main.yaml
# or as separate processes:
#   ros2 run svea_sim plant --ros-args --params-file config/ros/sim_main.yaml
#   ros2 run svea_control torque_controller --ros-args --params-file config/ros/sim_main.yaml
#   ros2 run svea_control impedance_controller --ros-args --params-file config/ros/sim_main.yaml
#   ros2 run svea_control scenario_driver --ros-args -p scenario_file:=main
# Config names resolve under share/svea_control/config (or the repository's config/).
# svea-bringup writes the same kind of file (runs/*/params.yaml) for each run. Keys are
# /**/<node>, so the file applies in any namespace (svea.launch.py namespace:=...).
/**/control_node:
  ros__parameters:
    joint: sim              # the simulated plant (svea_sim); can: the CAN hardware node
/**/plant:
  ros__parameters:
    system_file: table2_svea
    mode: realtime          # or lockstep (then set scenario_file and duration here)
    rate_hz: 3000.0
    q0: [0.0]
    duration: 0.0
    scenario_file: ""
/**/torque_controller:
  ros__parameters:
    system_file: table2_svea
    controller_file: sim_svea_tc_df
    tau_d_max_age: 5        # realtime: use the newest tau_d up to 5 cycles old
/**/impedance_controller:
  ros__parameters:
    system_file: table2_svea
    controller_file: sim_svea_tc_df
    q_d: [0.0]
