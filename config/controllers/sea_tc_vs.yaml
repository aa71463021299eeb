description: >
  SEA TC-VS (37)-(38): the known non-passive baseline (Sec. IV-A, footnote 5);
  velocity PI servo P_w = 200, I_w = 2000; torque PI from sigma (svea's own rule).
impedance: {K_p: 100.0, K_d: 5.0}
torque: {law: sea_tc_vs, sigma: 10.0, P_w: 200.0, I_w: 2000.0}
signal:
  rate_hz: 3000.0                # controller rate of Sec. V-B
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
