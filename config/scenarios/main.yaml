name: main
description: >
  The main scenario of Sec. V-B: (i) from q = 0 the desired position steps to
  q_d = -0.2 rad; (ii) while the link holds it, a 10 Nm external push (the human
  interaction); (iii) q_d steps to +0.2 rad, which the link cannot reach because of
  the end stop at q = 0: a collision, after which every bounce must be smaller.
duration: 12.0
q0: 0.0
q_d:
  - {t: 0.0, value: -0.2}
  - {t: 6.0, value: 0.2}
tau_ext:
  - {start: 2.0, end: 4.0, value: 10.0}
