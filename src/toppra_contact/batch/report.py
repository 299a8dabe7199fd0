"""A batch's outputs in its folder: each task's files, ``summary.csv``, and a sweep's figure.

Written by the client only (workers return bytes), so a cluster's workers need no shared disk.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

from ..files import atomic_open, atomic_path, write_bytes, write_text
from .sweep import toml_text
from .worker import PlanResult

if TYPE_CHECKING:
    from ..analysis.figures import Figure

#: summary.csv's columns; a sweep adds one per swept key, named by its dotted key.
COLUMNS = ("task", "name", "status", "tf", "approach", "contact", "retract", "binding", "max_torque_ratio", "error")
SEGMENTS = ("approach", "contact", "retract")


def write_result(result: PlanResult, directory: Path, provenance: dict[str, Any] | None = None) -> dict[str, Any]:
    """Write a result's files and its ``NAME.json`` (the ``plan --json`` object) under ``directory``.

    ``provenance`` (what made it: :mod:`.resume`) goes into ``NAME.json`` under that key. Each
    file is written whole or not at all, ``NAME.json`` last: where it is, the others are.
    """
    for relative, content in result.files.items():
        target = directory / relative
        target.parent.mkdir(parents=True, exist_ok=True)
        write_bytes(target, content)
    summary = dict(result.summary)
    if "export" in summary:
        summary["export"] = {**summary["export"], "path": str(directory / summary["export"]["path"])}
    figures = [str(directory / f) for f in result.files if f.endswith(".png")]
    if figures:
        summary["figures"] = figures
    if provenance is not None:
        summary["provenance"] = provenance
    target = directory / f"{result.name}.json"
    target.parent.mkdir(parents=True, exist_ok=True)
    write_text(target, json.dumps(summary) + "\n")  # last: a NAME.json means its files are all there
    return summary


def _binding(value: Any) -> str:
    """The summary's ``binding`` (segment -> [{limit, joint, ratio}]) as one cell.

    ``approach: torque x, velocity y; contact: tool_speed``, the ratios left to ``NAME.json``.
    """
    if not isinstance(value, dict):
        return "" if value is None else str(value)
    return "; ".join(
        f"{segment}: " + ", ".join(_limit(e) for e in entries)
        for segment, entries in value.items()
        if isinstance(entries, list)
    )


def _limit(entry: Any) -> str:
    """``torque shoulder_lift_joint``, or ``tool_speed`` for a limit of no joint."""
    if not isinstance(entry, dict):
        return str(entry)
    return " ".join(str(entry[k]) for k in ("limit", "joint") if entry.get(k) is not None)


def row(result: PlanResult) -> dict[str, Any]:
    """A result's row of ``summary.csv``: empty cells where it has no plan; floats to all 17 digits."""
    s = result.summary
    durations = s.get("durations", {})
    cells = {
        "task": result.source,
        "name": result.name,
        "status": result.status,
        "tf": repr(s["tf"]) if "tf" in s else "",
        **{k: repr(durations[k]) if k in durations else "" for k in SEGMENTS},
        "binding": _binding(s.get("binding")),
        "max_torque_ratio": repr(s["max_torque_ratio"]) if "max_torque_ratio" in s else "",
        "error": result.error or "",
    }
    # a swept value as written in the task file, strings without their quotes (a CSV quotes its own)
    return {**cells, **{key: v if isinstance(v, str) else toml_text(v) for key, v in result.values.items()}}


def write_summary(results: Sequence[PlanResult], path: Path, keys: Sequence[str] = ()) -> None:
    """``summary.csv``: one row per result, in order, the swept ``keys`` as more columns."""
    with atomic_open(path, "w", newline="", encoding="utf-8") as stream:
        writer = csv.DictWriter(stream, [*COLUMNS, *keys])
        writer.writeheader()
        writer.writerows(row(r) for r in results)


def plot_sweep(results: Sequence[PlanResult], settings: dict[str, list[Any]], path: Path) -> "Figure":
    """tf and each segment's time against each swept key's values (one column of panels per key).

    Each line holds the other keys fixed (one line per combination of their values); a task
    with no plan is a gap (NaN). Values that are not numbers (lists, strings) are placed evenly and
    labelled as written. Returns the figure's path and what it draws: per key, one entry per line
    with its ``label``, ``x``, ``tf`` and each segment's times, in the order drawn.
    """
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure as MplFigure

    from ..analysis.figures import Figure  # noqa: F811 (at run time)

    keys = list(settings)
    fig = MplFigure(figsize=(4.5 * len(keys), 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(keys), squeeze=False, sharex="col")
    data: dict[str, list[dict[str, Any]]] = {}
    for col, key in enumerate(keys):
        values = settings[key]
        drawn = data.setdefault(key, [])
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
        x_of = {toml_text(v): (float(v) if numeric else i) for i, v in enumerate(values)}
        others = [k for k in keys if k != key]
        lines: dict[tuple, list[PlanResult]] = {}
        for r in results:
            lines.setdefault(tuple(toml_text(r.values[k]) for k in others), []).append(r)
        for fixed, members in lines.items():
            label = ", ".join(f"{k} = {v}" for k, v in zip(others, fixed))
            x = np.array([x_of[toml_text(r.values[key])] for r in members])
            order = np.argsort(x, kind="stable")

            def times(get) -> np.ndarray:
                return np.array([get(r.summary) if "tf" in r.summary else np.nan for r in members])[order]

            line = {"label": label, "x": x[order], "tf": times(lambda s: s["tf"])}
            tf_line, = axes[0, col].plot(line["x"], line["tf"], "o-", label=label or "tf")
            for segment, style in zip(SEGMENTS, ("--", "-", ":")):
                line[segment] = times(lambda s: s["durations"][segment])
                axes[1, col].plot(
                    line["x"], line[segment], style, marker=".", color=tf_line.get_color(),
                    label=segment if len(lines) == 1 else None,
                )
            drawn.append(line)
        axes[0, col].set_ylabel("tf [s]")
        axes[1, col].set_ylabel("segment time [s]")
        axes[1, col].set_xlabel(key)
        if not numeric:
            axes[1, col].set_xticks(range(len(values)), [toml_text(v) for v in values], fontsize="small", rotation=12)
        if len(lines) > 1 and len(lines) <= 8:
            axes[0, col].legend(fontsize="small")
        if len(lines) == 1:
            axes[1, col].legend(fontsize="small")
        else:
            axes[1, col].set_title("dashed: approach, solid: contact, dotted: retract", fontsize="small")
        for ax in axes[:, col]:
            ax.grid(True, alpha=0.3)
    fig.suptitle(f"{results[0].source}: cycle time against the swept values" if results else "sweep")
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as temporary:
        fig.savefig(temporary, dpi=100)
    return Figure(path, data, fig)
