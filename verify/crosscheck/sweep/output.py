"""Sweep output: the CSV/Parquet table and the JSON record."""

from __future__ import annotations

import csv
import io
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from verify.files import atomic_write_bytes

from .spec import PointResult, SweepResult

# -------------------------------------------------------------------------------------------- output


def required_ids(points: tuple[PointResult, ...]) -> list[str]:
    """Ids of the required certificates, in report order, over every point that ran."""
    seen: dict[str, None] = {}
    for p in points:
        for rid, _, _, req in p.rows:
            if req:
                seen.setdefault(rid, None)
    return list(seen)


def table_columns(result: SweepResult) -> list[str]:
    cols = ["index", "status", *(ax.name for ax in result.design.axes), "ok", "required_certified",
            "required_total", "certified", "refuted", "inconclusive"]
    if result.montecarlo_runs:
        cols += ["mc_runs", "mc_alarms", "mc_success_min"]
    cols += ["seconds", "error"]
    for rid in required_ids(result.points):
        cols += [f"{rid}:verdict", f"{rid}:margin"]
    for name in sampled_controllers(result.points):
        cols += [f"sampled/{name}:verdict", f"sampled/{name}:t_star"]
    return cols


def sampled_controllers(points: tuple[PointResult, ...]) -> list[str]:
    """Controllers with a sampled-loop verdict (the ``sampled`` option), in report order, over every point."""
    seen: dict[str, None] = {}
    for p in points:
        for name, _, _ in getattr(p, "sampled", ()):  # a store written before the option has no such field
            seen.setdefault(name, None)
    return list(seen)


def table_rows(result: SweepResult) -> list[dict[str, Any]]:
    """One dict per point, keyed by :func:`table_columns` (None where a value does not apply)."""
    ids = required_ids(result.points)
    sampled = sampled_controllers(result.points)
    out = []
    for p in result.points:
        ran = p.status == "ok"
        row: dict[str, Any] = {"index": p.index, "status": p.status, **dict(p.values),
                               "ok": p.ok if ran else None,
                               "required_certified": p.count("CERTIFIED", True) if ran else None,
                               "required_total": p.required_total if ran else None,
                               "certified": p.count("CERTIFIED") if ran else None,
                               "refuted": p.count("REFUTED") if ran else None,
                               "inconclusive": p.count("INCONCLUSIVE") if ran else None}
        if result.montecarlo_runs:
            mc = p.montecarlo or {}
            row |= {"mc_runs": mc.get("runs"), "mc_alarms": mc.get("alarms"), "mc_success_min": mc.get("success_min")}
        row |= {"seconds": round(p.seconds, 3), "error": p.reason or None}
        by_id = {rid: (v, m) for rid, v, m, _ in p.rows}
        for rid in ids:
            verdict, margin = by_id.get(rid, (None, None))
            row[f"{rid}:verdict"], row[f"{rid}:margin"] = verdict, margin
        loops = {name: (v, t) for name, v, t in getattr(p, "sampled", ())}
        for name in sampled:
            verdict, t_star = loops.get(name, (None, None))
            row[f"sampled/{name}:verdict"], row[f"sampled/{name}:t_star"] = verdict, t_star
        out.append(row)
    return out


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)  # shortest round-trip form: the CSV reads back bit for bit
    return str(value)


def write_table(result: SweepResult, directory: str | Path) -> list[Path]:
    """Write ``table.csv`` (and ``table.parquet`` when pyarrow is importable) atomically into ``directory``."""
    directory = Path(directory)
    columns, rows = table_columns(result), table_rows(result)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row.get(c)) for c in columns])
    written = [directory / "table.csv"]
    atomic_write_bytes(written[0], buffer.getvalue().encode())
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    table = pa.Table.from_pylist([{c: r.get(c) for c in columns} for r in rows])
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    written.append(directory / "table.parquet")
    atomic_write_bytes(written[1], sink.getvalue().to_pybytes())
    return written


def sweep_to_json(result: SweepResult, versions: dict | None = None) -> dict:
    """The whole sweep as JSON: design, seeds, options, versions, campaign summary and every point's rows."""
    d, c = result.design, result.campaign
    return {
        "format": "formcert-sweep/1",
        "name": d.name, "description": d.description, "sweep_file": d.file, "config": d.config,
        "design": d.kind, "seed": d.seed, "n_points": len(d.points),
        "axes": [{"name": ax.name, "patterns": list(ax.patterns), "paths": list(ax.labels),
                  "values": None if ax.values is None else list(ax.values), "low": ax.low, "high": ax.high,
                  "scale": ax.scale} for ax in d.axes],
        "options": d.options_given,
        "montecarlo": {"runs": result.montecarlo_runs},
        "versions": versions or {},
        "campaign": {"executor": c.executor, "store": c.store, "seed": c.seed, "spawn_prefix": list(c.spawn_prefix),
                     "payload_sha256": c.payload_sha256, "finished": c.finished, "failed": c.failed,
                     "resumed": c.resumed, "computed": result.computed, "wall_seconds": c.wall_seconds,
                     "started_at": c.started_at},
        "summary": {"certified": result.certified, "not_certified": sum(1 for p in result.points if p.ok is False),
                    "invalid": result.invalid, "failed": result.failed},
        "points": [{"index": p.index, "values": dict(p.values), "status": p.status, "reason": p.reason, "ok": p.ok,
                    "composition_seed": p.composition_seed,
                    "seconds": p.seconds if math.isfinite(p.seconds) else None,  # NaN: the worker died
                    "montecarlo": p.montecarlo,
                    "sampled_loop": [{"controller": n, "verdict": v, "t_star": t}
                                     for n, v, t in getattr(p, "sampled", ())],
                    "certificates": [{"id": rid, "verdict": v, "margin": m, "required": req}
                                     for rid, v, m, req in p.rows]} for p in result.points],
    }


def stderr_say(start: float, quiet: bool = False) -> Callable[[str], None]:
    def say(msg: str) -> None:
        if not quiet:
            sys.stderr.write(f"[{time.perf_counter() - start:7.1f}s] {msg}\n")
            sys.stderr.flush()

    return say
