<?xml version="1.0"?>
<!--
  lwr7: a 7-joint light-weight arm for svea's coupled-link tests and examples
  (config/systems/lwr7.yaml puts a Table II SvEA actuator in every joint).

  LWR-like: seven revolute joints in the light-weight-robot layout (a shoulder of two
  joints, an upper-arm rotation, the elbow, a forearm rotation and a two-joint wrist),
  torque-controlled.  The links are those of the Franka Emika Panda, because its
  identification is published complete (masses, centres of mass and inertia tensors of
  every link, physically feasible):

    C. Gaz, M. Cognetti, A. Oliva, P. Robuffo Giordano, A. De Luca, "Dynamic
    Identification of the Franka Emika Panda Robot With Retrieval of Feasible Parameters
    Using Penalty-Based Optimization", IEEE Robotics and Automation Letters 4(4), 2019,
    Supplementary material, Tables VIII (masses, centres of mass) and IX (inertia tensors
    about the centres of mass), as the authors' repository gives them
    (github.com/marcocognetti/FrankaEmikaPandaDynModel,
    matlab/ConvertDynPars2VREP/DynPars2VREP.m).

  The complete physical parameters of the DLR-LWR III / KUKA LWR 4 that the test-bench
  joint comes from are not in the sources available here; replace the <inertial>
  elements with an LWR identification where one is at hand.

  Frames: the modified Denavit-Hartenberg frames of the same paper (a = 0, 0, 0, 0.0825,
  -0.0825, 0, 0.088; d = 0.333, 0, 0.316, 0, 0.384, 0, 0; alpha = 0, -pi/2, pi/2, pi/2,
  -pi/2, pi/2, pi/2; flange d = 0.107), the frames franka_description's URDF uses: each
  link's frame is its joint's, the joint turning about its z axis.  The centres of mass
  and the inertia tensors are given in those frames, so each <inertial> is the table's
  row as it stands.
  test/control/core/test_rigid_body.py holds tau_g(q) of this file to the identified
  model's own gravity vector (the authors' get_GravityVector.m, from the dynamic
  coefficients) within 0.25 Nm of its 50 Nm: the retrieved parameters reproduce the
  coefficients closely, not exactly, as the paper reports.

  Limits: the Panda's joint ranges and speeds (Franka Emika, robot and interface
  specifications), but joint4's upper one: -2.0 rad is the system file's elbow stop, the
  end of its free motion (the Panda's is -0.0698).  effort is the system file's tau_m_max
  (the Table II motor of the bench, 100 Nm), not the Panda's drives (87 / 12 Nm);
  damping is its plant.D_l.
-->
<robot name="lwr7">
  <link name="base_link"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="100.0" velocity="2.175"/>
    <dynamics damping="0.01"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.003875 0.002081 0" rpy="0 0 0"/>
      <mass value="4.970684"/>
      <inertia ixx="0.70337" ixy="-0.000139" ixz="0.006772" iyy="0.70661" iyz="0.019169" izz="0.009117"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="100.0" velocity="2.175"/>
    <dynamics damping="0.01"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="-0.003141 -0.02872 0.003495" rpy="0 0 0"/>
      <mass value="0.646926"/>
      <inertia ixx="0.007962" ixy="-0.003925" ixz="0.010254" iyy="0.02811" iyz="0.000704" izz="0.025995"/>
    </inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="100.0" velocity="2.175"/>
    <dynamics damping="0.01"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.027518 0.039252 -0.066502" rpy="0 0 0"/>
      <mass value="3.228604"/>
      <inertia ixx="0.037242" ixy="-0.004761" ixz="-0.011396" iyy="0.036155" iyz="-0.012805" izz="0.01083"/>
    </inertial>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-2.0" effort="100.0" velocity="2.175"/>
    <dynamics damping="0.01"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="-0.05317 0.104419 0.027454" rpy="0 0 0"/>
      <mass value="3.587895"/>
      <inertia ixx="0.025853" ixy="0.007796" ixz="-0.001332" iyy="0.019552" iyz="0.008641" izz="0.028323"/>
    </inertial>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="100.0" velocity="2.61"/>
    <dynamics damping="0.01"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="-0.011953 0.041065 -0.038437" rpy="0 0 0"/>
      <mass value="1.225946"/>
      <inertia ixx="0.035549" ixy="-0.002117" ixz="-0.004037" iyy="0.029474" iyz="0.000229" izz="0.008627"/>
    </inertial>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="100.0" velocity="2.61"/>
    <dynamics damping="0.01"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0.060149 -0.014117 -0.010517" rpy="0 0 0"/>
      <mass value="1.666555"/>
      <inertia ixx="0.001964" ixy="0.000109" ixz="-0.001158" iyy="0.004354" iyz="0.000341" izz="0.005433"/>
    </inertial>
  </link>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="100.0" velocity="2.61"/>
    <dynamics damping="0.01"/>
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0.010517 -0.004252 0.061597" rpy="0 0 0"/>
      <mass value="0.735522"/>
      <inertia ixx="0.012516" ixy="-0.000428" ixz="-0.001196" iyy="0.010027" iyz="-0.000741" izz="0.004815"/>
    </inertial>
  </link>
  <joint name="flange" type="fixed">
    <parent link="link7"/>
    <child link="flange"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
  <link name="flange"/>
</robot>
