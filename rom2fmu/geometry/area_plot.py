"""PNG of the lumen area along each branch with the segments the ROM uses (``--plot``)."""
from __future__ import annotations

import math
import os

from rom2fmu.atomic import atomic_path
from rom2fmu.geometry.segments import SegmentedTree


def write_area_plot(tree: SegmentedTree, path: str | os.PathLike[str], title: str = "") -> None:
    """One panel per branch: sampled area against path [cm, cm^2], segment boundaries as
    vertical lines, each segment's model area (linear between its end areas) drawn over it,
    stenosis segments shaded, samples whose slice failed (area from the MISR) marked.
    Written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    branches = list(tree.branches.values())
    ncol = min(4, len(branches))
    nrow = math.ceil(len(branches) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.0 * ncol, 2.8 * nrow), squeeze=False)
    cap_at = {(e.branch, e.end): c for c, e in tree.caps.items()}
    for ax, b in zip(axes.flat, branches):
        ax.plot(b.path_cm, b.area_cm2, color="0.5", lw=1.0, label="sections")
        if b.area_from_misr is not None and b.area_from_misr.any():
            m = b.area_from_misr
            ax.plot(b.path_cm[m], b.area_cm2[m], "x", color="tab:orange", ms=3, label="MISR fallback")
            ax.legend(fontsize=6, loc="best")
        for s in b.segments:
            if s.stenosis:
                ax.axvspan(s.start_cm, s.end_cm, color="tab:red", alpha=0.15)
            ax.plot([s.start_cm, s.end_cm], [s.area_in_cm2, s.area_out_cm2], color="tab:blue", lw=2.0)
            ax.axvline(s.start_cm, color="tab:blue", lw=0.6, ls=":")
        label = f"branch {b.id}"
        ends = [cap_at[(b.id, e)] for e in ("inlet", "outlet") if (b.id, e) in cap_at]
        if ends:
            label += f" ({', '.join(ends)})"
        f_total = sum(s.stenosis_factor for s in b.segments)
        ax.set_title(f"{label}\n{len(b.segments)} segment(s), sum f = {f_total:.3g} cm$^{{-4}}$", fontsize=8)
        ax.set_xlabel("path [cm]", fontsize=8)
        ax.set_ylabel("area [cm$^2$]", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(branches):]:
        ax.set_visible(False)
    fig.suptitle(title or f"lumen area along each branch (segments: {tree.mode}; "
                          "blue = model, shaded = stenosis)", fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
