# How robust is the composition of examples/three_robots.yaml (k1 = 1, d = 0.1 m, W_max = 0.1 rad/s)?
# 5 x 5 x 2 = 50 points: the gain k1 of every controller (tied), the camera offset d of every robot
# (tied) and the bound W_max on the leader's turn rate assumed by every certificate.
#
#   verify sweep examples/three_robots.yaml examples/sweeps/three_robots_k1_d_wmax.yaml --workers 1
#
# The bearings psi13^d = 155.545 deg and psi23^d = 215.876 deg of the example solve eq. (19) for
# d = 0.1 exactly; they are not re-solved per point, so the map also shows how far "SB13C prepares
# S13S23C" and "SB23C prepares S13S23C" survive a camera mounted elsewhere.
name: three_robots_k1_d_wmax
description: "k1 (all controllers) x d (all robots) x W_max around the paper's 3-robot example"
design: grid
seed: 0
parameters:
  k1:
    paths: ["controllers.*.k1"]       # SB12, SB13, SB23, S13S23 and AVOID3 (NAV3 has no k1)
    values: [0.5, 0.75, 1.0, 1.5, 2.0]
  d:
    paths: ["robots.*.d"]
    values: [0.06, 0.08, 0.1, 0.12, 0.14]
  W_max:
    path: assumptions.W_max
    values: [0.1, 0.15]
# Cheaper searches (sound: only the exact checker certifies): the orientation scans use 1000 points
# instead of 4000 and the switched-stability findings, which never decide the verdict, are skipped.
# The domain box keeps its 10 bisections: prepares relations are decided against the certified
# domains, and with 3 bisections "SB23 prepares S13S23" turns REFUTED at the example's own values.
options:
  switched: false
  grid: 1000
