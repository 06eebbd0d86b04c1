"""verify/formation/vertex_scan.py: the scans' BLAS runs on one thread during a certification, and only then."""

from __future__ import annotations

from pathlib import Path

from threadpoolctl import threadpool_info

from hybrid.config import load_config
from verify.formation.domains import DomainOptions, certify_controllers
from verify.formation.vertex_scan import single_threaded_blas

ROOT = Path(__file__).resolve().parents[3]


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_certification_runs_blas_on_one_thread_and_restores_it():
    before = _blas_threads()
    assert before, "numpy's BLAS must be visible to threadpoolctl for this test to mean anything"
    seen = []
    formation = load_config(ROOT / "examples" / "sbc_experiment.yaml")
    results = certify_controllers(formation, DomainOptions(grid=400, box_steps=4),
                                  progress=lambda msg: seen.append(_blas_threads()))
    assert results and seen and all(threads == [1] * len(threads) for threads in seen)
    assert _blas_threads() == before
    with single_threaded_blas():
        assert set(_blas_threads()) == {1}
    assert _blas_threads() == before
