"""Study plots (matplotlib, Agg backend, PNG): actions, planning times, actions vs distance."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from polyroute.atomic_write import atomic_file
from polyroute.errors import BackendMissingError
from polyroute.studies.records import StudyError, TrialRecord

#: File names of the plots in a study folder.
PLOTS = {
    "actions": "actions_hist.png",
    "planning_time": "planning_time.png",
    "actions_vs_distance": "actions_vs_distance.png",
}


def _pyplot():  # noqa: ANN202 - returns the pyplot module
    try:
        import matplotlib
    except ImportError as exc:
        raise BackendMissingError(
            "study plots need matplotlib; install it with `pip install matplotlib`"
        ) from exc
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def write_plots(records: Sequence[TrialRecord], out_dir: str | Path) -> dict[str, str]:
    """Write the three plots of ``records`` into ``out_dir``; returns ``{plot: file name}``."""
    plt = _pyplot()
    out = Path(out_dir)
    groups: dict[str, list[TrialRecord]] = defaultdict(list)
    for record in records:
        groups[record.variant].append(record)
    variants = sorted(groups)

    fig, ax = plt.subplots(figsize=(7, 4))
    cap = max((r.max_actions for r in records), default=30)
    bins = np.arange(0, cap + 2) - 0.5
    for variant in variants:
        actions = [r.actions for r in groups[variant] if r.outcome == "matched"]
        ax.hist(actions, bins=bins, histtype="step", linewidth=1.8, label=f"{variant} (matched)")
    ax.set_xlabel("elementary pick-and-place actions until matched")
    ax.set_ylabel("trials")
    ax.set_title("Actions per matched trial")
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, out / PLOTS["actions"])
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4))
    for variant in variants:
        times = [
            it.route_time_s * 1e3 for r in groups[variant] for it in r.iterations if it.route_time_s
        ]
        if times:
            edges = np.logspace(np.log10(max(min(times), 1e-4)), np.log10(max(times)) + 0.01, 40)
            ax.hist(times, bins=edges, histtype="step", linewidth=1.8, label=variant)
    ax.axvline(1.0, color="k", linestyle="--", linewidth=1, label="paper: < 1 ms")
    ax.set_xscale("log")
    ax.set_xlabel("routing time per step [ms]")
    ax.set_ylabel("routing steps")
    ax.set_title("Planning time per routing step")
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, out / PLOTS["planning_time"])
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k, variant in enumerate(variants):
        group = [r for r in groups[variant] if r.start_distance is not None]
        x = np.array([r.start_distance for r in group], dtype=float) + (k - 1) * 0.12
        y = np.array([r.actions for r in group], dtype=float)
        ok = np.array([r.outcome == "matched" for r in group], dtype=bool)
        (line,) = ax.plot(x[ok], y[ok], "o", markersize=4, alpha=0.6, label=f"{variant} matched")
        ax.plot(x[~ok], y[~ok], "x", markersize=4, alpha=0.6, color=line.get_color())
    top = max([r.start_distance or 0 for r in records] + [1])
    ax.plot([0, top], [0, top], "k:", linewidth=1, label="actions = distance")
    ax.set_xlabel("modified edit distance of the start (paper's tunnel costs)")
    ax.set_ylabel("elementary actions (x: not matched)")
    ax.set_title("Actions against the start's edit distance")
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, out / PLOTS["actions_vs_distance"])
    plt.close(fig)
    return dict(PLOTS)


def _save(fig: object, path: Path) -> None:
    """Write ``fig`` as a PNG atomically (a killed or failed write leaves no torn plot)."""
    with atomic_file(path, binary=True, error=StudyError) as handle:
        fig.savefig(handle, format="png", dpi=110)  # type: ignore[attr-defined]
