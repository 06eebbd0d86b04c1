"""Figures a control engineer would put in a paper: every mode on the mode axis, wrapped bearings, one unit per
axis (named), nothing clipped without a note, colour-blind-safe colours, no hold promised when none happens."""

from __future__ import annotations

import math
import re
from pathlib import Path

import matplotlib.colors as mcolors
import numpy as np
import pytest

from hybrid.config import load_config
from sim.batch import SimulationOptions, simulate
from sim.plots import PALETTE, simulation_figure, wrap_degrees

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def three():
    f = load_config(ROOT / "examples" / "three_robots.yaml")
    return f, simulate(f, SimulationOptions(duration=6.0, seed=1))


def test_wrap_degrees_window_and_gaps():
    v = np.array([170.0, 179.0, 181.0, 190.0, 395.0])
    w = wrap_degrees(v, 180.0)
    assert np.all((w[np.isfinite(w)] >= 0) & (w[np.isfinite(w)] < 360))
    assert w[4] == pytest.approx(35.0)  # 395 deg is 35 deg
    gap = wrap_degrees(np.array([350.0, 370.0]), 180.0)
    assert gap[0] == pytest.approx(350.0) and np.isnan(gap[1])  # across the window's edge: a gap, not a line
    near_zero = wrap_degrees(np.array([-10.0, 350.0, 5.0]), 0.0)
    assert np.allclose(near_zero[[0, 2]], [-10.0, 5.0])


def test_simulation_figure(three):
    f, run = three
    fig = simulation_figure(run, f)
    axes = fig.axes
    mode_ax = axes[1]
    labels = [t.get_text() for t in mode_ax.get_yticklabels()]
    assert labels == [m.name for m in f.modes]  # every mode, also those never visited
    for ax in axes:
        assert "held" not in ax.get_title()  # three_robots holds nobody
        label = ax.get_ylabel()
        if ax is mode_ax:
            continue  # categorical
        assert re.search(r"\[[^\]]+\]$", label), (ax.get_title(), label)  # a unit on every axis
        assert not re.search(r"\[.*\].*\[", label)  # and only one
    bearings = [ax for ax in axes if ax.get_ylabel() == "psi [deg]"][0]
    lo, hi = bearings.get_ylim()
    assert hi - lo == pytest.approx(360.0)
    for line in bearings.lines:
        y = np.asarray(line.get_ydata(), dtype=float)
        y = y[np.isfinite(y)]
        assert np.all((y >= lo) & (y <= hi))  # wrapped: nothing beyond the window (today: up to ~400 deg)
    allowed = {mcolors.to_hex(c) for c in PALETTE} | {mcolors.to_hex("0.7"), mcolors.to_hex("0.4")}
    for ax in axes:
        for line in ax.lines:
            assert mcolors.to_hex(line.get_color()) in allowed, (ax.get_title(), line.get_color())
    # an axis whose limits cut samples says so
    for ax in axes:
        lo, hi = ax.get_ylim()
        outside = sum(int(np.sum((np.asarray(ln.get_ydata(), float) < lo) | (np.asarray(ln.get_ydata(), float) > hi)))
                      for ln in ax.lines if len(ln.get_ydata()) > 2)
        notes = [t.get_text() for t in ax.texts if "off-scale" in t.get_text()]
        assert (outside == 0) or notes, ax.get_title()
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_hold_named_only_when_it_happens():
    f = load_config(ROOT / "examples" / "sbc_experiment.yaml")  # holds R2 at 65 s
    short = simulate(f, SimulationOptions(duration=4.0, seed=8))
    fig = simulation_figure(short, f)
    assert all("held" not in ax.get_title() for ax in fig.axes)
    import matplotlib.pyplot as plt

    plt.close(fig)
    assert math.isclose(f.simulation.disturbances[0].start, 65.0)
