description: >
  A two-link arm in the vertical plane (config/robots/planar2.urdf) with a Table II SvEA
  actuator in each joint: the links are one rigid-body tree, M(q) qddot + C(q, qdot) qdot
  + tau_g(q) of (3) from the description's inertias (plant.link_dynamics: urdf), gravity
  compensated with tau_g(q) of the same model (gravity.model: urdf).  The motor side (4),
  the elasticity (5), the friction and the end stops are per joint as on the test bench.
  An end stop on joint_b at +0.6 rad.  For tests and examples of the coupled arm.
joints: 2
robot_description: planar2
actuator:
  B: 1.62              # motor-side inertia [kg m^2], Table II
  K_j: 400.0           # joint stiffness [Nm/rad]
  D_j: 10.0            # joint viscosity [Nm s/rad]
  tau_m_max: 100.0     # motor saturation [Nm]
gravity:
  model: urdf          # tau_g(q) of the description's links
  g: 9.81              # along the description's -z
plant:
  link_dynamics: urdf               # M(q), C(q, qdot) qdot, tau_g(q) from robot_description
  D_l: 0.01                         # link viscous friction [Nm s/rad] (the URDF's <dynamics damping>)
  motor_coulomb: 12.0               # Coulomb friction [Nm]
  motor_viscous: 10.0               # viscous friction [Nm s/rad]
  coulomb_velocity: 0.001           # tanh regularisation of the Coulomb term [rad/s]
  end_stop:
    position: [0.0, 0.6]
    stiffness: [0.0, 10000.0]       # joint_a free, joint_b against a stop at +0.6 rad
    damping: 0.0
    side: upper
