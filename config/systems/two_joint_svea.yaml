description: >
  Two decoupled Table II SvEA joints (the bench of Fig. 10 twice, side by side): the
  plant models N independent single links (C(q, qdot) = 0, no coupling inertia), each
  with the Table II values and its own end stop near q = 0.  Every per-joint value may be
  a scalar (the same for both joints) or a list of two; the actuator's lists below are
  written out so that the file shows the layout.  The link damping values stay scalars:
  the controllers' sampled passivity guard checks one link_damping and motor_damping for
  every joint (its link_inertia is per joint, from plant.M).  For tests and examples of joint names and multi-joint
  topics.
joints: 2
joint_names: [joint_a, joint_b]
actuator:
  B: [1.62, 1.62]            # motor-side inertia [kg m^2]
  K_j: [400.0, 400.0]        # joint stiffness [Nm/rad]
  D_j: [10.0, 10.0]          # joint viscosity [Nm s/rad]
  tau_m_max: [100.0, 100.0]  # motor saturation [Nm]
gravity:
  model: none                # both links move in the horizontal plane
plant:
  M: 1.0                            # link inertia [kg m^2]
  D_l: 0.01                         # link viscous friction [Nm s/rad]
  motor_coulomb: [12.0, 12.0]       # Coulomb friction [Nm]
  motor_viscous: 10.0               # viscous friction [Nm s/rad]
  coulomb_velocity: 0.001           # tanh regularisation of the Coulomb term [rad/s]
  end_stop:
    position: [0.0, 0.0]            # an end stop near q = 0 on each joint
    stiffness: [10000.0, 10000.0]   # pure spring [Nm/rad]
    damping: 0.0
    side: upper                     # touched when q > position (one side for all joints)
