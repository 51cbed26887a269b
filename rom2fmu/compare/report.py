"""The comparison report: metrics.json, metrics.md and PNG plots, written as one directory.

The directory appears complete or not at all (written beside the target, then renamed).
Plots are matplotlib ``Figure`` objects saved directly (no pyplot, no global backend state).
"""
from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from rom2fmu.atomic import atomic_path
from rom2fmu.compare.comparison import Comparison
from rom2fmu.compare.metrics import KINDS
from rom2fmu.compare.waveforms import CapWaveforms
from rom2fmu.errors import InputError
from rom2fmu.physics import MMHG

_NAMES = {"avg": "average", "max": "maximum", "sys": "systolic", "dia": "diastolic"}


def metrics_dict(comparison: Comparison) -> dict[str, Any]:
    """The metrics in percent: cap averages under ``pressure_avg`` ... ``flow_dia``, and per cap."""
    err, ref = comparison.errors, comparison.reference
    out: dict[str, Any] = {}
    for quantity in ("pressure", "flow"):
        for kind in KINDS:
            out[f"{quantity}_{kind}"] = 100.0 * err.mean(quantity, kind)
    caps = {}
    for cap in ref.caps:
        entry: dict[str, Any] = {"model_cap": comparison.pairs[cap]}
        if cap in comparison.labels:
            entry["label"] = comparison.labels[cap]
        for quantity, per_cap in (("pressure", err.pressure), ("flow", err.flow)):
            for kind in KINDS:
                entry[f"{quantity}_{kind}"] = 100.0 * per_cap[cap][kind] if cap in per_cap else None
        caps[cap] = entry
    out.update(
        units="percent",
        caps=caps,
        inlet=ref.inlet,
        samples=int(ref.time_s.size),
        period_s=comparison.model.period_s,
        t_sys_s=float(ref.time_s[err.i_sys]),
        t_dia_s=float(ref.time_s[err.i_dia]),
        pairing=comparison.pairing,
        notes=list(comparison.notes),
        results=comparison.model.source,
        reference=ref.source,
    )
    return out


def format_table(comparison: Comparison) -> str:
    """A markdown table of every cap's metrics [%] and the cap averages (inlet flow excluded)."""
    metrics = metrics_dict(comparison)
    head = ["cap", "model cap"] + [f"P {k}" for k in KINDS] + [f"Q {k}" for k in KINDS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def cell(value: float | None) -> str:
        return "-" if value is None else f"{value:.2f}"

    for cap, entry in metrics["caps"].items():
        row = [cap + (" (inlet)" if cap == metrics["inlet"] else ""), entry["model_cap"]]
        row += [cell(entry[f"{q}_{k}"]) for q in ("pressure", "flow") for k in KINDS]
        lines.append("| " + " | ".join(row) + " |")
    row = ["**mean over caps**", ""] + [f"**{metrics[f'{q}_{k}']:.2f}**" for q in ("pressure", "flow") for k in KINDS]
    lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def write_report(comparison: Comparison, out_dir: str | Path) -> Path:
    """Write metrics.json, metrics.md, ``cap_<name>.png`` per cap and, when both sides have
    branches, ``branch_pressure_systole.png`` into ``out_dir`` (replaced as a whole)."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{out_dir}: exists and is not a directory; give a report directory for -o")
    metrics = metrics_dict(comparison)
    with atomic_path(out_dir) as tmp:
        tmp.mkdir()
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        (tmp / "metrics.md").write_text(_markdown(comparison, metrics))
        for cap in comparison.reference.caps:
            _plot_cap(comparison, cap, tmp / f"cap_{_safe(cap)}.png")
        if comparison.reference.branches and comparison.model.branches:
            _plot_branches(comparison, tmp / "branch_pressure_systole.png")
    return out_dir


def _markdown(comparison: Comparison, metrics: dict[str, Any]) -> str:
    notes = "".join(f"- {n}\n" for n in metrics["notes"])
    return (
        f"# {Path(metrics['results']).name} against {Path(metrics['reference']).name}\n\n"
        f"Errors in percent (Pfaller et al. 2022): pressure normalised by the cap's mean reference "
        f"pressure, flow by the cap's reference flow range; systole t = {metrics['t_sys_s']:.4g} s, "
        f"diastole t = {metrics['t_dia_s']:.4g} s (extremes of the reference inlet flow); "
        f"{metrics['samples']} reference samples; the inlet's flow is prescribed and excluded.\n"
        f"Caps paired by {metrics['pairing']}.\n\n"
        f"{format_table(comparison)}\n\n{notes}"
    )


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def _cycle(w: CapWaveforms, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A model's samples ordered by phase, closed at the end of the period for plotting."""
    phase = np.mod(w.time_s, w.period_s)
    order = np.argsort(phase)
    return np.append(phase[order], phase[order][0] + w.period_s), np.append(y[order], y[order][0])


def _figure(rows: int, cols: int, size: tuple[float, float]):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="tight")
    return fig, fig.subplots(rows, cols, squeeze=False)


def _plot_cap(comparison: Comparison, cap: str, path: Path) -> None:
    ref, model, m_cap = comparison.reference, comparison.model, comparison.pairs[cap]
    fig, axes = _figure(1, 2, (10, 3.6))
    title = cap + (f" ({comparison.labels[cap]})" if cap in comparison.labels else "") + f"  <->  model {m_cap}"
    fig.suptitle(title)
    for ax, quantity, scale, unit in (
        (axes[0, 0], "pressure", 1.0 / MMHG, "pressure [mmHg]"),
        (axes[0, 1], "flow", 1.0, "flow [mL/s], positive downstream"),
    ):
        ref_y = getattr(ref, quantity)[cap]
        style = "o-" if ref.time_s.size <= 60 else "-"  # markers only where samples are few (3D caps)
        ax.plot(ref.time_s, ref_y * scale, style, ms=3.5, color="black", label=f"reference ({Path(ref.source).name})")
        model_y = getattr(model, quantity).get(m_cap)
        if model_y is not None:
            t, y = _cycle(model, model_y)
            ax.plot(t, y * scale, "-", color="tab:red", label=f"model ({Path(model.source).name})")
        ax.set_xlabel("time in cycle [s]")
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize="small")
    fig.savefig(path, dpi=110)


def _short(source: str) -> str:
    """A result file named with its folder (``oned/results.csv``): solvers' file names repeat."""
    path = Path(source)
    return f"{path.parent.name}/{path.name}" if path.parent.name else path.name


def _plot_branches(comparison: Comparison, path: Path) -> None:
    """Pressure along each branch path at peak systole (the reference's), both sides."""
    ref, t_sys = comparison.reference, comparison.reference.time_s[comparison.errors.i_sys]
    model = comparison.model.at_times(np.array([t_sys]))
    names = [b for b in ref.branches if b in model.branches]
    cols = min(4, len(names)) or 1
    rows = -(-len(names) // cols) or 1
    fig, axes = _figure(rows, cols, (max(6.4, 3.2 * cols), 2.8 * rows))  # wide enough for the title
    fig.suptitle(f"pressure along each branch at peak systole (t = {t_sys:.4g} s)")
    for ax, name in zip(axes.flat, names):
        r, m = ref.branches[name], model.branches[name]
        ax.plot(r.path_cm, r.pressure[:, comparison.errors.i_sys] / MMHG, "o-", ms=3, color="black",
                label=f"reference: {_short(ref.source)}")
        ax.plot(m.path_cm, m.pressure[:, 0] / MMHG, "s--", ms=3, color="tab:red",
                label=f"model: {_short(comparison.model.source)}")
        ax.set_title(name, fontsize="medium")
        ax.set_xlabel("path [cm]")
        ax.set_ylabel("pressure [mmHg]")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(names):]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize="small")
    fig.savefig(path, dpi=110)
