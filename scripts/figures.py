"""Regenerate the shipped simulation figures and their numbers in ``docs/figures.md`` from the simulations.

No number of the generated part is typed by hand. One command (from the repository root, ~30 s)::

    .venv/bin/python scripts/figures.py            # rewrites docs/figures/*.png and the page's generated part
    .venv/bin/python scripts/figures.py --check    # exit 1 if a figure or the page is stale (the tests run it)

The page's generated part is everything between ``<!-- figures:begin -->`` and ``<!-- figures:end -->``; the
discussion around it is prose. Each figure is one simulation of a shipped config at its own seed, with the
EKF in the loop (as ``verify simulate CONFIG --plot F`` draws it), and its table also reports the same config
run on the true state. A table gives the mode sequence, every desired-mode follower's final distance and
bearing from each leader, and for an SSC follower the side it ends on (the sign of the triangle's
orientation) beside the side its config certifies: a run that ends in the mirror triangle says so.

``--check`` does not compare image bytes (they change with matplotlib and FreeType versions): every PNG
carries, in its ``Description`` text chunk, the SHA-256 of the config file and of the numbers its table
shows; the check recomputes both and requires the page's text and every figure's digest to match.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hybrid.config import load_config  # noqa: E402
from sim.batch import SimulationOptions, simulate  # noqa: E402
from sim.metrics import final_shape, summary  # noqa: E402

PAGE = ROOT / "docs" / "figures.md"
BEGIN, END = "<!-- figures:begin -->", "<!-- figures:end -->"
COMMAND = ".venv/bin/python scripts/figures.py"
TAG = "formcert-figure"


@dataclass(frozen=True)
class Figure:
    """One shipped figure: the config it simulates and the file it is drawn to (both relative to the root)."""

    name: str
    config: str
    path: str
    title: str


FIGURES = (
    Figure("fig6", "examples/three_robots.yaml", "docs/figures/fig6_three_robots.png",
           "Fig. 6: three robots under the paper's range rules"),
    Figure("fig6_certified", "examples/three_robots_certified.yaml", "docs/figures/fig6_three_robots_certified.png",
           "Fig. 6 under the rules synthesized from the certificates"),
    Figure("fig8", "examples/sbc_experiment.yaml", "docs/figures/fig8_sbc_experiment.png",
           "Fig. 8: separation-bearing control with a manual hold"),
)


def _run(fig: Figure, ekf: bool):
    formation = load_config(ROOT / fig.config)
    return formation, simulate(formation, SimulationOptions(ekf=ekf))


def facts(formation, result) -> dict:
    """The numbers a table shows, rounded as shown (the digest is taken over exactly these)."""
    s = summary(result, formation)
    shape = {}
    for robot, e in final_shape(result, formation).items():
        row = {"controller": e["controller"],
               "from": {lead: [round(v["distance"], 3), round(v["bearing_deg"], 1)] for lead, v in e["from"].items()}}
        if "side" in e:
            row["side"], row["config_side"] = e["side"], e["config_side"]
        shape[robot] = row
    return {"seed": s["seed"], "final_mode": s["final_mode"],
            "modes": [[round(m["time"], 2), m["mode"]] for m in s["mode_sequence"]],
            "chattering": len(s["chattering"]), "singularities": len(s["singularities"]),
            "collision": s["collision"], "shape": shape,
            "min_obstacle_clearance": {r: round(v, 3) for r, v in s["min_obstacle_clearance"].items()}}


def _modes(f: dict) -> str:
    step = lambda entries: " -> ".join(f"{m} @{t:g} s" for t, m in entries)
    if len(f["modes"]) <= 12:
        return step(f["modes"])
    return f"{len(f['modes'])} entries: {step(f['modes'][:6])} -> ... -> {step(f['modes'][-2:])}"


def _shape(row: dict) -> str:
    parts = [f"{lead}: {d:.3f} m at {b:.1f} deg" for lead, (d, b) in row["from"].items()]
    text = f"{row['controller']}: " + ", ".join(parts)
    if "side" in row:
        verdict = "the certified triangle" if row["side"] == row["config_side"] else "**the mirror triangle**"
        text += f"; ends on the {row['side']} (config: {row['config_side']}): {verdict}"
    return text


def table(fig: Figure, ekf: dict, ideal: dict) -> str:
    lines = [f"### {fig.title}", "", f"`verify simulate {fig.config} --plot {fig.path}` (seed {ekf['seed']}); "
             f"figure: [{Path(fig.path).name}](figures/{Path(fig.path).name})", "",
             "| quantity | EKF in the loop | true state |", "| --- | --- | --- |",
             f"| mode sequence | {_modes(ekf)} | {_modes(ideal)} |",
             f"| final mode | {ekf['final_mode']} | {ideal['final_mode']} |"]
    for robot in ekf["shape"]:
        lines.append(f"| {robot} at the end | {_shape(ekf['shape'][robot])} | {_shape(ideal['shape'][robot])} |")
    clear = lambda f: ", ".join(f"{r} {v:.3f} m" for r, v in f["min_obstacle_clearance"].items()) or "no obstacle"
    lines.append(f"| smallest obstacle clearance | {clear(ekf)} | {clear(ideal)} |")
    lines.append(f"| chattering / singularity reports | {ekf['chattering']} / {ekf['singularities']} | "
                 f"{ideal['chattering']} / {ideal['singularities']} |")
    return "\n".join(lines) + "\n"


def digest(fig: Figure, ekf: dict, ideal: dict) -> str:
    h = hashlib.sha256((ROOT / fig.config).read_bytes())
    h.update(json.dumps([ekf, ideal], sort_keys=True).encode())
    return h.hexdigest()


def render() -> tuple[str, dict[Path, tuple[str, object]]]:
    """The page's generated part, and per figure file its digest and a function drawing its PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sim.plots import simulation_figure

    parts, files = [f"Generated by `{COMMAND}` (`--check`: exit 1 if stale); do not edit by hand.", ""], {}
    for fig in FIGURES:
        formation, res = _run(fig, ekf=True)
        formation_i, res_i = _run(fig, ekf=False)
        ekf, ideal = facts(formation, res), facts(formation_i, res_i)
        parts.append(table(fig, ekf, ideal))
        tag = f"{TAG} {fig.name} sha256:{digest(fig, ekf, ideal)}"

        def draw(res=res, formation=formation, tag=tag) -> bytes:
            figure = simulation_figure(res, formation)
            buffer = io.BytesIO()
            try:
                figure.savefig(buffer, format="png", dpi=120, bbox_inches="tight", metadata={"Description": tag})
            finally:
                plt.close(figure)
            return buffer.getvalue()

        files[ROOT / fig.path] = (tag, draw)
    return "\n".join(parts).rstrip("\n") + "\n", files


def png_description(path: Path) -> str | None:
    """The ``Description`` text chunk of a PNG file (None when there is none or the file is missing)."""
    from PIL import Image

    if not path.exists():
        return None
    with Image.open(path) as image:
        return image.text.get("Description") if hasattr(image, "text") else None


def replace_section(page: str, section: str) -> str:
    if page.count(BEGIN) != 1 or page.count(END) != 1 or page.index(BEGIN) > page.index(END):
        raise ValueError(f"{PAGE} needs exactly one '{BEGIN}' followed by one '{END}'")
    head, rest = page.split(BEGIN, 1)
    return f"{head}{BEGIN}\n{section}{END}{rest.split(END, 1)[1]}"


def stale(section: str, files: dict) -> list[str]:
    """What is out of date: the page's generated part, a missing figure, a figure drawn from other data."""
    out = []
    page = PAGE.read_text()
    if replace_section(page, section) != page:
        out.append(f"{PAGE.relative_to(ROOT)}: the generated part differs from the simulations")
    for path, (tag, _) in files.items():
        have = png_description(path)
        if have != tag:
            out.append(f"{path.relative_to(ROOT)}: drawn from other data ({have or 'no formcert digest'})")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if a figure or the page is stale")
    args = ap.parse_args(argv)
    section, files = render()
    if args.check:
        problems = stale(section, files)
        for p in problems:
            print(f"stale: {p}; run {COMMAND}", file=sys.stderr)
        if not problems:
            print(f"up to date: {PAGE.relative_to(ROOT)} and {len(files)} figures")
        return 1 if problems else 0
    from verify.files import atomic_write_bytes, atomic_write_text

    for path, (_, draw) in files.items():
        atomic_write_bytes(path, draw())
        print(f"wrote {path.relative_to(ROOT)}")
    atomic_write_text(PAGE, replace_section(PAGE.read_text(), section))
    print(f"wrote {PAGE.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
