description: >
  A 7-joint light-weight arm (config/robots/lwr7.urdf: the LWR layout, the identified
  links of Gaz et al. 2019) with the Table II SvEA actuator in every joint: the links
  are one rigid-body tree, M(q), C(q, qdot) qdot and tau_g(q) of (3) from the
  description (plant.link_dynamics: urdf), gravity compensated with tau_g(q) of the same
  model (gravity.model: urdf).  The motor side (4), the elasticity (5), the friction and
  the end stops are per joint.  An end stop on joint4 (the elbow) at -2.0 rad.
joints: 7
robot_description: lwr7
actuator:
  B: 1.62              # motor-side inertia [kg m^2], Table II, every joint
  K_j: 400.0           # joint stiffness [Nm/rad]
  D_j: 10.0            # joint viscosity [Nm s/rad]
  tau_m_max: 100.0     # motor saturation [Nm]
gravity:
  model: urdf          # tau_g(q) of the description's links
  g: 9.81              # along the description's -z
plant:
  link_dynamics: urdf               # M(q), C(q, qdot) qdot, tau_g(q) from robot_description
  D_l: 0.01                         # link viscous friction [Nm s/rad]
  motor_coulomb: 12.0               # Coulomb friction [Nm]
  motor_viscous: 10.0               # viscous friction [Nm s/rad]
  coulomb_velocity: 0.001           # tanh regularisation of the Coulomb term [rad/s]
  end_stop:
    position: [0.0, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0]
    stiffness: [0.0, 0.0, 0.0, 10000.0, 0.0, 0.0, 0.0]   # joint4 against a stop at -2.0 rad
    damping: 0.0
    side: upper
