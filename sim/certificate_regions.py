"""Monte Carlo regions read from formcert certificate files (``roa`` / ``invariant`` sublevel sets).

:func:`region_from_certificate` turns the certified set ``{V <= level}`` of a ``formcert-certificate/1`` file
into a :class:`sim.regions.SublevelRegion` in a controller's sampled coordinates
(:func:`sim.montecarlo.state_names`); :func:`regions_from_directory` reads a directory of certificates and
simple region files (:func:`sim.regions.load_region`). Files are read through :mod:`proofs` (the file format),
never re-checked here: run ``verify check-certificate`` on them first.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hybrid.formation import Formation
from proofs.certificate import read_certificate
from proofs.exceptions import CertificateFormatError

from .montecarlo import sampled_kind, state_names
from .regions import RegionFileError, SampleRegion, SublevelRegion, load_region

__all__ = ["region_from_certificate", "regions_from_directory"]


def region_from_certificate(path: str | Path, formation: Formation, controller,
                            state_map: dict[str, str] | None = None, pilot: int = 200_000) -> SublevelRegion:
    """The certified region ``{V <= level}`` of a ``formcert-certificate/1`` file (kind ``roa`` or
    ``invariant``) in ``controller``'s sampled coordinates.

    Each certificate state must be a name of the kind's coordinates (:meth:`sim.kinds.SimKind.coordinates`:
    the sampled coordinates and their errors, e.g. ``e_l``, ``e_psi`` and the paper's ``e1, e2, e3``),
    directly or via ``state_map`` (certificate name -> coordinate name); states that recast an angle
    (``sin``/``cos`` of it) are evaluated from that angle. The sampling box is the bounding box of the set
    found by a pilot of ``pilot`` points in the physical domain, widened by 10 %. The certificate is *not*
    re-checked here: run ``verify check-certificate`` on it first.
    """
    path = Path(path)
    try:
        cert = read_certificate(path)
    except CertificateFormatError as exc:
        raise RegionFileError(" ".join(str(exc).split())) from None
    claim = cert.claim
    if claim.kind not in ("roa", "invariant"):
        raise RegionFileError(f"{path}: claim kind '{claim.kind}' does not define a region (need roa or invariant)")
    V, level = claim.data.V, float(claim.data.level)
    kind = sampled_kind(controller)
    coords = kind.coordinates(controller)
    recast = {a.sin_name: (np.sin, a.angle) for a in claim.system.angles}
    recast.update({a.cos_name: (np.cos, a.angle) for a in claim.system.angles})
    state_map = dict(state_map or {})
    fns = []
    for state in claim.system.states:
        if state in recast:
            fn, angle = recast[state]
            base = state_map.get(angle, angle)
            if base not in coords:
                raise RegionFileError(f"{path}: angle '{angle}' is not one of {sorted(coords)}")
            fns.append(lambda x, fn=fn, g=coords[base]: fn(g(x)))
            continue
        name = state_map.get(state, state)
        if name not in coords:
            raise RegionFileError(f"{path}: state '{state}' is not one of {sorted(coords)} (map it with state_map)")
        fns.append(coords[name])
    variables = V.variables

    def V_num(x):
        values = {s: fn(x) for s, fn in zip(claim.system.states, fns, strict=True)}
        return V.evaluate_generic([values.get(v, 0.0) for v in variables], convert=float)

    names = state_names(controller)
    # the pilot's physical domain: the validity box with any separation above 0.05 (d = 0)
    lo, hi = (np.array(b) for b in kind.validity_bounds(controller, formation.sensors.r2, 0.0))
    rng = np.random.default_rng(0)
    pts = lo + (hi - lo) * rng.random((pilot, 3))
    values = np.asarray(V_num(pts))
    centre = pts[int(np.argmin(values))]
    inside = pts[values <= level]
    # a small set needs a finer pilot: shrink the pilot box about the point of least V until it holds
    # enough points, and accept it only if the set does not touch the shrunken box's walls
    for scale in (0.5, 0.25, 0.1, 0.05, 0.02, 0.01):
        if len(inside) >= 200:
            break
        half = (hi - lo) / 2 * scale
        b_lo, b_hi = np.maximum(centre - half, lo), np.minimum(centre + half, hi)
        cand = b_lo + (b_hi - b_lo) * rng.random((pilot, 3))
        cand_in = cand[np.asarray(V_num(cand)) <= level]
        if len(cand_in) >= 200:
            wall = 0.01 * (b_hi - b_lo)
            touches = ((cand_in.min(axis=0) < b_lo + wall) & (b_lo > lo)) | \
                ((cand_in.max(axis=0) > b_hi - wall) & (b_hi < hi))
            if touches.any():
                raise RegionFileError(f"{path}: {{V <= {level:g}}} is too thin to sample in the physical domain")
            inside = cand_in
    if len(inside) < 10:
        raise RegionFileError(f"{path}: {{V <= {level:g}}} is (nearly) empty in the physical domain")
    span = inside.max(axis=0) - inside.min(axis=0)
    box_lo = np.maximum(inside.min(axis=0) - 0.05 * span, lo)
    box_hi = np.minimum(inside.max(axis=0) + 0.05 * span, hi)
    return SublevelRegion(names, V_num, level, tuple(box_lo), tuple(box_hi), True, str(path))


def regions_from_directory(directory: str | Path, formation: Formation) -> dict[str, SampleRegion]:
    """``<controller>.json`` files of a directory: formcert certificates or simple region files."""
    out: dict[str, SampleRegion] = {}
    for path in sorted(Path(directory).glob("*.json")):
        try:
            head = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise RegionFileError(f"{path}: not readable JSON: {exc}") from None
        if isinstance(head, dict) and str(head.get("format", "")).startswith("formcert-certificate/"):
            name = path.stem
            try:
                controller = formation.controller(name)
            except KeyError:
                raise RegionFileError(f"{path}: no controller '{name}' in {formation.name}") from None
            out[name] = region_from_certificate(path, formation, controller)
        else:
            name, region = load_region(path)
            out[name] = region
    return out
