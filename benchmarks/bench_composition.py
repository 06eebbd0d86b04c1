"""Time ``check-composition`` on the 3-robot and the 6-robot examples; print the time per follower.

The 3-robot run is the baseline of the same process: the ratio of the 6-robot time per follower to
it shows whether the cascade keeps the cost linear in the number of followers (ratio ~ 1).
Run: ``.venv/bin/python benchmarks/bench_composition.py`` (no assertions on times).
"""

from __future__ import annotations

import time
from pathlib import Path

from hybrid.config import load_config
from verify.composition import CompositionOptions, check_composition

ROOT = Path(__file__).resolve().parents[1]


def measure(name: str) -> tuple[float, int, str]:
    formation = load_config(ROOT / "examples" / f"{name}.yaml")
    start = time.perf_counter()
    report = check_composition(formation, name, CompositionOptions(switched=False))
    seconds = time.perf_counter() - start
    followers = len(formation.followers)
    n_ok = sum(1 for r in report.rows if r.required and r.verdict == "CERTIFIED")
    n_req = sum(1 for r in report.rows if r.required)
    return seconds, followers, f"{n_ok}/{n_req} required certified"


def main() -> None:
    base_s, base_n, base_note = measure("three_robots")
    print(f"three_robots: {base_s:7.1f} s total, {base_n} followers, {base_s / base_n:6.1f} s/follower ({base_note})")
    six_s, six_n, six_note = measure("six_robots")
    print(f"six_robots:   {six_s:7.1f} s total, {six_n} followers, {six_s / six_n:6.1f} s/follower ({six_note})")
    print(f"time per follower, six / three: {(six_s / six_n) / (base_s / base_n):.2f}x "
          f"(1.0 = linear in the number of followers)")
    print(f"3-robot check: {base_s:.1f} s (target 60 s on 2 cores)")


if __name__ == "__main__":
    main()
