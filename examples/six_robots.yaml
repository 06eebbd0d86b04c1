# Six robots in a wedge, mixing separation-bearing (SBC) and separation-separation (SSC) control.
# R1 leads; R2/R4 form the left arm and R3/R6 the right arm by SBC; R3 closes the triangle with
# R1 and R2 by SSC, R5 sits behind R2 and R3 by SSC. Each SSC robot falls back to an SBC on its
# first leader while it cannot see both leaders inside r1.
name: six_robots
description: "A 6-robot wedge: SBC arms with two SSC triangles and SBC fall-backs"
seed: 6
robots:
  - {name: R1, pose: [0.0, 0.0, 0.0], d: 0.1}
  - {name: R2, pose: [-1.2, 0.8, 10.0], d: 0.1, v_max: 2.0, w_max: 4.0}
  - {name: R3, pose: [-0.6, -1.0, -20.0], d: 0.1, v_max: 2.0, w_max: 4.0}
  - {name: R4, pose: [-2.2, 1.3, 0.0], d: 0.1, v_max: 2.0, w_max: 4.0}
  - {name: R5, pose: [-2.3, 0.4, 15.0], d: 0.1, v_max: 2.0, w_max: 4.0}
  - {name: R6, pose: [-1.6, -1.6, 0.0], d: 0.1, v_max: 2.0, w_max: 4.0}
reference:
  robot: R1
  v: "0.4"
  w: "0.05*sin(0.1*t)"
controllers:
  SB12: {type: SBC, robot: R2, leader: R1, l_d: 1.0, psi_d: 150.0, k1: 1.0, k2: 1.0}
  SB13: {type: SBC, robot: R3, leader: R1, l_d: 1.0, psi_d: 210.0, k1: 1.0, k2: 1.0}
  S13S23: {type: SSC, robot: R3, leaders: [R1, R2], l_d: [1.0, 1.0], k1: 1.0, side: left}
  SB24: {type: SBC, robot: R4, leader: R2, l_d: 1.0, psi_d: 150.0, k1: 1.0, k2: 1.0}
  SB25: {type: SBC, robot: R5, leader: R2, l_d: 1.0, psi_d: 210.0, k1: 1.0, k2: 1.0}
  S25S35: {type: SSC, robot: R5, leaders: [R2, R3], l_d: [1.0, 1.0], k1: 1.0, side: right}
  SB36: {type: SBC, robot: R6, leader: R3, l_d: 1.0, psi_d: 210.0, k1: 1.0, k2: 1.0}
sensors: {r1: 1.5, r2: 3.0, rate: 30, range_noise: 0.01, bearing_noise: 0.5}
modes:
  start: {R2: SB12, R3: SB13, R4: SB24, R5: SB25, R6: SB36}
  left: {R2: SB12, R3: S13S23, R4: SB24, R5: SB25, R6: SB36}
  back: {R2: SB12, R3: SB13, R4: SB24, R5: S25S35, R6: SB36}
  wedge: {R2: SB12, R3: S13S23, R4: SB24, R5: S25S35, R6: SB36}
switching:
  R3:
    - {when: "l13 < r1 and l23 < r1", use: S13S23}
    - {when: "l13 >= r1 or l23 >= r1", use: SB13}
  R5:
    - {when: "l25 < r1 and l35 < r1", use: S25S35}
    - {when: "l25 >= r1 or l35 >= r1", use: SB25}
desired_mode: wedge
initial_mode: start
assumptions: {V_min: 0.35, V_max: 0.45, W_max: 0.05, c1: 0.5, c2: 0.5}
simulation: {duration: 40.0}
