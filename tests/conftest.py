"""Tests mirror the packages (``tests/proofs/``, ``tests/hybrid/``, ``tests/sim/``, ``tests/verify/...``), so a
module's tests are found by its path. Shared test fixtures live here at the top: ``formcert_systems`` (ROA
systems written by others) and ``formcert_regions`` (published numbers), importable from every subfolder."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
