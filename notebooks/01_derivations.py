# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 01 — Derivations: the paper's claims table
#
# Every numbered formula and theorem of Fierro, Das, Kumar and Ostrowski, *Hybrid Control of
# Formations of Robots*, is treated as a hypothesis and checked against the sympy derivation in
# `hybrid/derivation.py` / `hybrid/kinematics.py` (`hybrid.paper_claims.build_claims`), for the paper's
# Section 4 example `examples/three_robots.yaml`. Each claim is *confirmed*, *refuted* (with a
# counterexample) or *conditional* (with the condition under which it holds).
#
# Run: `.venv/bin/jupytext --to ipynb --execute notebooks/01_derivations.py` (or let
# `tests/test_notebooks.py` execute it). Outputs are never committed.

# %%
import time
from pathlib import Path

import hybrid
import hybrid.formation
from hybrid.paper_claims import build_claims
from hybrid.config import load_config

ROOT = Path(hybrid.__file__).resolve().parents[1]
CONFIG = ROOT / "examples" / "three_robots.yaml"
formation = load_config(CONFIG)
t0 = time.perf_counter()
claims = build_claims(formation)
by_id = {c.id: c for c in claims}
print(f"{len(claims)} claims in {time.perf_counter() - t0:.1f} s")

# %% [markdown]
# ## Conventions
#
# The derivations are only meaningful under one set of conventions; formcert states them once, in
# the docstring of `hybrid/formation.py` (quoted verbatim below). Under these the paper's control
# laws (2)–(3), (6)–(7) and (10)–(11) hold *exactly*; under the other conventions tried
# (`hybrid.paper_claims.convention_residuals`) they do not.

# %%
conventions = hybrid.formation.__doc__.split("Conventions", 1)[1]
print("Conventions" + conventions)

# %% [markdown]
# ## The claims table

# %%
from IPython.display import Markdown, display


def cell(text, n=160):
    text = " ".join(str(text).split()).replace("|", "\\|")
    return text if len(text) <= n else text[: n - 1] + "…"


rows = ["| id | verdict | statement | condition / counterexample |", "| --- | --- | --- | --- |"]
rows += [f"| `{c.id}` | **{c.verdict}** | {cell(c.statement, 110)} | {cell(c.condition_or_counterexample)} |"
         for c in claims]
display(Markdown("\n".join(rows)))

# %%
from collections import Counter

counts = Counter(c.verdict for c in claims)
print(dict(counts))

# %% [markdown]
# ## Refuted and conditional claims, each beside its counterexample
#
# For every claim that is not simply confirmed we print the paper's statement, what formcert
# derived instead (the condition or the counterexample) and the evidence (a residual in normal
# form, or a numeric witness evaluated at the config's robots, gains and `d`).
#
# * **sdoc-singular** — the paper says SDoC is undefined at `gamma_0j - gamma_ij = ±k·π/2`; the
#   derived determinant is `-d·cos(gamma_0j - gamma_ij)`, which vanishes only at *odd* multiples
#   of π/2. The counterexample `k = 0` has a non-zero determinant: the controller is defined there.
# * **eq19** — the bearing formula for the triangle holds only for `d = 0`: `l23` is measured from
#   R2's *centre*, which sits `d` behind R2's controlled point. This is why the example uses
#   `psi13^d = 155.545°` rather than the formula's 150°.
# * **eq14**, **thm2.1**, **thm2.2** — the orientation error is driven by a *non-vanishing*
#   perturbation (zero only when the leader drives straight with zero output errors), so `e_theta`
#   is ultimately bounded, not convergent; quantified in notebook 02.
# * **mode:q4** — the autonomous-navigation controller has no closed loop in the paper.

# %%
for c in claims:
    if c.verdict == "confirmed":
        continue
    print(f"=== {c.id}: {c.verdict.upper()}")
    print(f"paper:    {c.statement}")
    print(f"derived:  {c.condition_or_counterexample}")
    print(f"evidence: {c.evidence}")
    print()

# %% [markdown]
# ## Key numbers (asserted)

# %%
assert by_id["sdoc-singular"].verdict == "refuted"
assert "k = 0" in by_id["sdoc-singular"].condition_or_counterexample
assert by_id["eq19"].verdict == "conditional"
assert "d = 0" in by_id["eq19"].condition_or_counterexample
for cid in ("eq1", "eq2-3", "eq5", "eq5-exact", "eq6-7", "eq8", "eq9", "eq10-11", "eq12", "eq13", "ssc-singular"):
    assert by_id[cid].verdict == "confirmed", cid
assert by_id["eq14"].verdict == "conditional"
assert by_id["thm2.1"].verdict in ("conditional", "refuted")
assert counts["refuted"] >= 1 and counts["conditional"] >= 3
print("all assertions hold")
