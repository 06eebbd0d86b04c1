"""Cross-checks of certificates by simulation: Monte Carlo campaigns against certified regions.

The layer between the search (:mod:`verify.formation` certifies domains and goals), the campaign engine
(:mod:`verify.campaign`, which knows nothing of formations) and the independent simulator (:mod:`sim`, which
knows nothing of :mod:`verify`): :mod:`verify.crosscheck.certified_regions` turns certified sets into the
regions and setups :mod:`sim.montecarlo` samples, and :func:`verify.crosscheck.montecarlo.run_montecarlo`
runs the chunks on any executor and scores them (:mod:`sim.montecarlo_report`).
"""
