"""formcert's reference simulator: batch RK4 of unicycle formations with camera, EKF and supervisor.

The independent witness of the certificates: it imports :mod:`hybrid` (the model) and :mod:`proofs` (to read
certificate files), never :mod:`verify`. Modules: :mod:`sim.batch` (``simulate``), :mod:`sim.controllers`
(the paper's laws), :mod:`sim.kinds` (each controller kind's law, outputs and Monte Carlo coordinates,
registered by kind name), :mod:`sim.ekf` (leader-velocity EKF, see ``docs/ekf.md``), :mod:`sim.sensors`
(camera), :mod:`sim.supervisor` (decision modules), :mod:`sim.obstacles`, :mod:`sim.metrics`,
:mod:`sim.regions` (sets of initial states as data), :mod:`sim.montecarlo` and :mod:`sim.montecarlo_report`
(runs from sampled states and their statistics; the campaign is driven by :mod:`verify.crosscheck`),
:mod:`sim.certificate_regions`, :mod:`sim.run_montecarlo` (whole-run checks) and :mod:`sim.plots`.
"""
