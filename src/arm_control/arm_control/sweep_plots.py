"""The figures of a sweep: each chosen metric against each swept number
(``metrics.png``), the objective over a two-parameter grid (``heatmap.png``), and the
Pareto front of two metrics among the runs that meet the constraint (``pareto.png``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from arm_control.sweep_spec import Constraint, SweepSpec

__all__ = ["pareto_front", "plot_sweep"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _numbers(rows, name, values=False) -> np.ndarray:
    """A column as numbers (NaN where not one); a swept list by its last element (a
    trajectory's end time, the last link's mass)."""
    out = []
    for r in rows:
        v = r["values"].get(name) if values else r.get(name)
        if values and isinstance(v, list) and v:
            v = v[-1]
        number = isinstance(v, (int, float)) and not isinstance(v, bool)
        out.append(float(v) if number else math.nan)
    return np.array(out)


def _label(spec: SweepSpec, name: str) -> str:
    """A swept list is drawn by its last element: say so."""
    r = spec.ranges.get(name, {})
    listed = any(isinstance(v, list) for v in spec.grid.get(name, []))
    return f"{name}[-1]" if listed or "factor" in r or isinstance(r.get("low"), list) else name


def pareto_front(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Indices of the points no other point beats in both (both minimized), by ``a``."""
    order = np.argsort(a, kind="stable")
    front, best = [], math.inf
    for k in order:
        if np.isfinite(a[k]) and np.isfinite(b[k]) and b[k] < best:
            front.append(k)
            best = b[k]
    return np.array(front, dtype=int)


def _chosen(rows, spec: SweepSpec, minimize) -> list[str]:
    if spec.metrics:
        return list(spec.metrics)[:6]
    named = [m for m in (minimize, spec.constraint and spec.constraint.column, *spec.pareto) if m]
    if named:
        return list(dict.fromkeys(named))
    ok = next((r for r in rows if not r.get("error")), {})
    return [k for k in ok if "_rms_" in k][:4]


def plot_sweep(
    rows, spec: SweepSpec, out: Path, minimize=None, constraint: Constraint | None = None
):
    plt = _plt()
    paths = []
    ok = [r for r in rows if not r.get("error")]
    swept = [n for n in spec.names if np.isfinite(_numbers(ok, n, values=True)).any()]
    metrics = [m for m in _chosen(ok, spec, minimize) if np.isfinite(_numbers(ok, m)).any()]
    if ok and swept and metrics:
        fig, axes = plt.subplots(
            len(metrics), len(swept), figsize=(3.6 * len(swept), 2.6 * len(metrics)), squeeze=False
        )
        for i, m in enumerate(metrics):
            y = _numbers(ok, m)
            for j, n in enumerate(swept):
                ax = axes[i, j]
                ax.plot(_numbers(ok, n, values=True), y, "o", ms=4, alpha=0.8)
                ax.set(
                    xlabel=_label(spec, n) if i == len(metrics) - 1 else "",
                    ylabel=m if j == 0 else "",
                )
                ax.grid(alpha=0.3)
        fig.suptitle(f"{spec.path.stem}: {len(ok)} runs ({len(rows) - len(ok)} failed)")
        paths.append(_save(plt, fig, out / "metrics.png"))
    grid = [n for n in spec.grid if n in swept]
    target = minimize or (metrics[0] if metrics else None)
    if ok and len(spec.grid) == 2 and len(grid) == 2 and not spec.ranges and target:
        xs, ys = (sorted(set(_numbers(ok, n, values=True))) for n in grid)
        z = np.full((len(ys), len(xs)), np.nan)
        for r, v in zip(ok, _numbers(ok, target)):
            z[
                ys.index(float(_numbers([r], grid[1], True)[0])),
                xs.index(float(_numbers([r], grid[0], True)[0])),
            ] = v
        fig, ax = plt.subplots(figsize=(6, 4.6))
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
        ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
        for (iy, ix), v in np.ndenumerate(z):
            if np.isfinite(v):
                ax.text(ix, iy, f"{v:.3g}", ha="center", va="center", fontsize=7, color="w")
        fig.colorbar(im, ax=ax, label=target)
        ax.set(
            xlabel=_label(spec, grid[0]),
            ylabel=_label(spec, grid[1]),
            title=f"{target} over the grid",
        )
        paths.append(_save(plt, fig, out / "heatmap.png"))
    if ok and len(spec.pareto) == 2:
        a, b = (_numbers(ok, m) for m in spec.pareto)
        meets = np.array([constraint is None or constraint.met(r) for r in ok])
        fig, ax = plt.subplots(figsize=(6, 4.6))
        ax.plot(
            a[~meets],
            b[~meets],
            "x",
            color="0.6",
            label=f"not {constraint}" if constraint else None,
        )
        ax.plot(
            a[meets],
            b[meets],
            "o",
            color="tab:blue",
            ms=4,
            label="meets the constraint" if constraint else "runs",
        )
        idx = np.flatnonzero(meets)
        front = idx[pareto_front(a[meets], b[meets])] if idx.size else idx
        ax.plot(a[front], b[front], "-s", color="tab:red", ms=5, label="Pareto front")
        ax.set(xlabel=spec.pareto[0], ylabel=spec.pareto[1], title="the trade-off")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        paths.append(_save(plt, fig, out / "pareto.png"))
    return paths


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=90, bbox_inches="tight", pad_inches=0.08)
    plt.close(fig)
    return path
