name: lwr7_main
description: >
  The main scenario of Sec. V-B on the 7-joint arm of config/systems/lwr7.yaml: from the
  ready pose (0, -0.785, 0, -2.356, 0, 1.571, 0.785) rad, (i) the upper arm lifts,
  q_d of joint2 to -0.6 rad, and the arm holds the pose against gravity; (ii) a 5 Nm push
  on joint2; (iii) q_d of joint4 (the elbow) steps to -1.7 rad, past its end stop at
  -2.0 rad: a collision of the elbow while the other joints hold.
duration: 10.0
q0: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
q_d:
  - {t: 0.0, value: [0.0, -0.6, 0.0, -2.356, 0.0, 1.571, 0.785]}
  - {t: 6.0, value: [0.0, -0.6, 0.0, -1.7, 0.0, 1.571, 0.785]}
tau_ext:
  - {start: 2.0, end: 4.0, value: [0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0]}
