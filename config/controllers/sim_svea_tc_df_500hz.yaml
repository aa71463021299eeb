description: >
  500 Hz variant of sim_svea_tc_df.yaml (same gains and filters): the rate at which the demo graph, as separate processes with the recorder, answers nearly every state within the period on a 2-core machine.
 
  Fig. 13 / Table III (SvEA): SvEA TC-DF (16)+(18), sigma = 21.5443 with rule (47)
  (L_p = 464.1589/D_j, L_i = 10000/D_j), impedance K_p = 100, K_d = 20.
impedance:
  K_p: 100.0   # [Nm/rad]
  K_d: 20.0    # [Nm s/rad]
torque:
  law: svea_tc_df
  sigma: 21.5443
  load_comp: 1.0     # full B*qddot cancellation (never more, Sec. IV-C)
  gravity_ff: true
signal:
  rate_hz: 500.0                 # 500 Hz variant (the paper runs 3 kHz)
  encoder_resolution_arcsec: 1.0 # link and motor encoders, 1 arcsec (Sec. V-B)
  tau_j_resolution: 0.0          # joint torque measured without quantisation
  # First-order low-pass cut-offs [Hz] of the numerically differentiated
  # signals (Fig. 11). The paper does not give its values; these keep qddot_c
  # usable at 1 arcsec / 3 kHz, and with them the SEA TC-DF reproduces the
  # trade-off of Fig. 12 (K_d = 20 degrades after the collision, K_d = 5 does
  # not) while the SvEA TC-DF of Fig. 13 is unaffected. See README.
  fc_qdot: 40.0
  fc_qddot: 10.0
  fc_thetadot: 40.0
  fc_tau_j_dot: null             # tau_j_dot: plain backward difference
  delay_samples: 0
