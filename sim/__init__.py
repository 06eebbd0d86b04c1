"""formcert's reference simulator: batch RK4 of unicycle formations with camera, EKF and supervisor.

Modules: :mod:`sim.batch` (``simulate``), :mod:`sim.controllers` (the paper's laws),
:mod:`sim.ekf` (leader-velocity EKF, see ``docs/ekf.md``), :mod:`sim.sensors` (camera),
:mod:`sim.supervisor` (decision modules), :mod:`sim.obstacles`, :mod:`sim.metrics`,
:mod:`sim.montecarlo` (region checks) and :mod:`sim.plots`.
"""
