name: planar2_main
description: >
  The main scenario of Sec. V-B on the two-link arm of config/systems/planar2_svea.yaml:
  (i) from hanging straight down the arm lifts to q_d = (0.5, 0.3) rad and holds the pose
  against gravity; (ii) a 5 Nm push on joint_a; (iii) q_d of joint_b steps to 0.9 rad,
  past its end stop at 0.6 rad: a collision of joint_b while joint_a holds.
duration: 10.0
q0: [0.0, 0.0]
q_d:
  - {t: 0.0, value: [0.5, 0.3]}
  - {t: 6.0, value: [0.5, 0.9]}
tau_ext:
  - {start: 2.0, end: 4.0, value: [5.0, 0.0]}
