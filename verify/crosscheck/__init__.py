"""Cross-checks of certificates by simulation: Monte Carlo campaigns against certified regions, sweeps.

The layer between the search (:mod:`verify.formation` certifies domains and goals), the campaign engine
(:mod:`verify.campaign`, which knows nothing of formations) and the independent simulator (:mod:`sim`, which
knows nothing of :mod:`verify`): :mod:`verify.crosscheck.certified_regions` turns certified sets into the
regions and setups :mod:`sim.montecarlo` samples, and :func:`verify.crosscheck.montecarlo.run_montecarlo`
runs the chunks on any executor and scores them (:mod:`sim.montecarlo_report`). Parameter sweeps of the
composition check (:mod:`verify.crosscheck.sweep`) run one point per campaign chunk. Nothing below this
floor imports it.
"""
