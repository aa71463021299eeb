<?xml version="1.0"?>
<!--
  planar2: a two-link arm that swings in the vertical x-z plane, for fast tests of the
  coupled link dynamics (3) with M(q), C(q, qdot) qdot and tau_g(q) (config/systems/
  planar2_svea.yaml puts a Table II SvEA actuator in each joint).

  Both joints turn about +y.  At q = 0 the arm hangs straight down (-z, against gravity's
  -z the links point down), so tau_g = 0 there and, for one joint, tau_g = m g l sin q as
  in svea's pendulum model.  Every value is chosen, not measured: uniform rods of length
  l = 0.5 m, the centre of mass in the middle (lc = 0.25 m), I_yy = m l^2 / 12 about it
  (the rods' other two axes get the same value: they do not enter a planar motion).

    link   mass    length   lc      I_yy = m l^2 / 12
    link1  2.0 kg  0.5 m    0.25 m  0.0416667 kg m^2
    link2  1.5 kg  0.5 m    0.25 m  0.03125 kg m^2

  With these, at q = 0: M(q) = [[1.041667, 0.3125], [0.3125, 0.125]] kg m^2 (the joint-space
  inertia of test/control/core/test_rigid_body.py's hand-derived formulas), and the largest
  gravity torque, arm horizontal, is (2.0 * 0.25 + 1.5 * 0.5 + 1.5 * 0.25) * 9.81 = 15.94 Nm
  on joint_a.  The limits are a half turn each way, but joint_b's upper one: 0.6 rad is its end
  stop (plant.end_stop), the end of its free motion; effort is the actuator's tau_m_max.
-->
<robot name="planar2">
  <link name="base_link"/>

  <joint name="joint_a" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="100.0" velocity="2.0944"/>
    <dynamics damping="0.01"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0416667" ixy="0" ixz="0" iyy="0.0416667" iyz="0" izz="0.0416667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.5"/></geometry>
    </visual>
  </link>

  <joint name="joint_b" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 -0.5" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1416" upper="0.6" effort="100.0" velocity="2.0944"/>
    <dynamics damping="0.01"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.03125" ixy="0" ixz="0" iyy="0.03125" iyz="0" izz="0.03125"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.5"/></geometry>
    </visual>
  </link>
</robot>
