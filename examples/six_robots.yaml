# Six robots mixing separation-bearing (SBC) and separation-separation (SSC) control.
# Shape (R1's frame, heading +x): R2 and R4 line abreast to R1's left (SBC, psi^d = 90 deg), R6 to its
# right (SBC, psi^d = 270 deg); R3 closes the triangle behind R1 and R2, R5 the one behind R2 and R4
# (SSC). While an SSC robot cannot see both leaders inside r1 it follows its first leader by SBC.
# Bearings 155.545 deg: the SBC fall-backs aim at the SSC equilibrium exactly, which eq. (19) as
# printed misses for d > 0 (see examples/three_robots.yaml and `verify derive`, claim eq19).
# Why line abreast: a follower beside its leader (cos(psi^d) ~ 0) feels the leader's turning through a
# lever l cos(gamma)/d ~ 0; one behind it (a wedge, psi^d ~ 150 deg) through ~ 9x. `verify
# check-composition` certifies the former under the theorems' bounds and refutes the wedge's chains.
name: six_robots
description: "Six robots: SBC arms line abreast, two SSC triangles with SBC fall-backs"
seed: 6
robots:
  - {name: R1, pose: [0.0, 0.0, 0.0], d: 0.1}
  - {name: R2, pose: [-0.3, 1.2, 10.0], d: 0.1, v_max: 2.0, w_max: 4.0}
  - {name: R3, pose: [-1.3, 0.2, -15.0], d: 0.1, v_max: 2.0, w_max: 4.0}
  - {name: R4, pose: [-0.5, 2.3, 0.0], d: 0.1, v_max: 2.0, w_max: 4.0}
  - {name: R5, pose: [-1.6, 1.1, 20.0], d: 0.1, v_max: 2.0, w_max: 4.0}
  - {name: R6, pose: [0.2, -1.2, 0.0], d: 0.1, v_max: 2.0, w_max: 4.0}
reference:
  robot: R1
  v: "0.4"
  w: "0.05*sin(0.1*t)"
controllers:
  SB12: {type: SBC, robot: R2, leader: R1, l_d: 1.0, psi_d: 90.0, k1: 1.0, k2: 1.0}
  SB13: {type: SBC, robot: R3, leader: R1, l_d: 1.0, psi_d: 155.545, k1: 1.0, k2: 1.0}
  S13S23: {type: SSC, robot: R3, leaders: [R1, R2], l_d: [1.0, 1.0], k1: 1.0, side: left}
  SB24: {type: SBC, robot: R4, leader: R2, l_d: 1.0, psi_d: 90.0, k1: 1.0, k2: 1.0}
  SB25: {type: SBC, robot: R5, leader: R2, l_d: 1.0, psi_d: 155.545, k1: 1.0, k2: 1.0}
  S25S45: {type: SSC, robot: R5, leaders: [R2, R4], l_d: [1.0, 1.0], k1: 1.0, side: left}
  SB16: {type: SBC, robot: R6, leader: R1, l_d: 1.0, psi_d: 270.0, k1: 1.0, k2: 1.0}
sensors: {r1: 1.5, r2: 3.0, rate: 30, range_noise: 0.01, bearing_noise: 0.5}
modes:
  start: {R2: SB12, R3: SB13, R4: SB24, R5: SB25, R6: SB16}
  left: {R2: SB12, R3: S13S23, R4: SB24, R5: SB25, R6: SB16}
  back: {R2: SB12, R3: SB13, R4: SB24, R5: S25S45, R6: SB16}
  formed: {R2: SB12, R3: S13S23, R4: SB24, R5: S25S45, R6: SB16}
switching:
  R3:
    - {when: "l13 < r1 and l23 < r1", use: S13S23}
    - {when: "l13 >= r1 or l23 >= r1", use: SB13}
  R5:
    - {when: "l25 < r1 and l45 < r1", use: S25S45}
    - {when: "l25 >= r1 or l45 >= r1", use: SB25}
desired_mode: formed
initial_mode: start
assumptions: {V_min: 0.35, V_max: 0.45, W_max: 0.05, c1: 0.5, c2: 0.5}
simulation: {duration: 40.0}
