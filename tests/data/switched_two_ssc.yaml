# Variant of examples/three_robots.yaml for tests/verify/formation/test_switched.py (issue 4, section 4): R3 switches between
# two separation-separation controllers with the same leaders, separations and side but different gains
# (k1 = 1 far from its place, k1 = 2 close to it). Both modes share the desired equilibrium exactly, so a
# common Lyapunov function can exist; verify.formation.switched.common_lyapunov_search certifies one on a
# region around the desired formation.
name: three_robots_two_ssc
description: "R3 switches between two SSC gains (the modes share the equilibrium)"
seed: 1
robots:
  - {name: R1, pose: [0.0, 0.0, 30.0], d: 0.1}
  - {name: R2, pose: [1.5, 0.0, 0.0], d: 0.1, v_max: 2.0, w_max: 4.0}
  - {name: R3, pose: [0.2, 2.0, 30.0], d: 0.1, v_max: 2.0, w_max: 4.0}
reference:
  robot: R1
  v: "0.5"
  w: "0.1*sin(0.2*t)"
controllers:
  SB12: {type: SBC, robot: R2, leader: R1, l_d: 1.0, psi_d: 90.0, k1: 1.0, k2: 1.0}
  S13S23: {type: SSC, robot: R3, leaders: [R1, R2], l_d: [1.0, 1.0], k1: 1.0, side: left}
  S13S23F: {type: SSC, robot: R3, leaders: [R1, R2], l_d: [1.0, 1.0], k1: 2.0, side: left}
sensors: {r1: 1.5, r2: 3.0, rate: 30, range_noise: 0.01, bearing_noise: 0.5, dropout: 0.0}
modes:
  q1: {R2: SB12, R3: S13S23}
  q2: {R2: SB12, R3: S13S23F}
switching:
  R3:
    - {when: "l13 >= 0.9", use: S13S23}
    - {when: "l13 < 0.9", use: S13S23F}
desired_mode: q1
initial_mode: q1
assumptions: {V_min: 0.45, V_max: 0.55, W_max: 0.1, c1: 0.5, c2: 0.5, eps1: 0.05, eps2: 5.0}
simulation: {duration: 40.0, substeps: 2}
