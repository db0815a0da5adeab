"""PNG plots of a sweep's results (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tdem.app.sweeps.table import PERCENTILES, gauge_names


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    part = path.with_name(path.stem + ".part.png")
    fig.savefig(part, dpi=110, bbox_inches="tight")
    part.replace(path)
    return path


def write_plots(df, hz: dict, folder: str | Path, title: str = "") -> list[Path]:
    """Per gauge: histograms of kinetic energy and passing height with P50/95/99; run-out
    exceedance curve; rest/final positions in plan coloured by peak kinetic energy."""
    plt = _plt()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ok = df[df["status"] == "ok"]
    written = []
    for g in gauge_names(df):
        sel = ok[ok[f"{g}.crossed"].astype(bool)]
        if not len(sel):
            continue
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
        for ax, key, unit, scale in ((axes[0], "kinetic_energy", "kJ", 1e-3),
                                     (axes[1], "passing_height", "m", 1.0)):
            v = sel[f"{g}.{key}"].to_numpy(dtype=float) * scale
            v = v[np.isfinite(v)]
            one = v.size and np.ptp(v) <= 1e-12 * max(1.0, abs(float(v[0])))  # e.g. all at 1 m
            ax.hist(v, bins=1 if one else max(5, min(40, len(v) // 3 or 5)), color="0.6")
            for p, ls in zip(PERCENTILES, ("-", "--", ":")):
                x = hz["gauges"][g][key][f"p{p}"]
                if x is not None:
                    ax.axvline(x * scale, color="C3", ls=ls, label=f"P{p} {x * scale:.3g} {unit}")
            ax.set_xlabel(f"{key.replace('_', ' ')} [{unit}]")
            ax.set_ylabel("releases")
            ax.legend(fontsize=8)
        fig.suptitle(f"{title} gauge {g}: {hz['gauges'][g]['crossed']} of {hz['releases']} releases "
                     f"crossed (P = {hz['gauges'][g]['probability']:.2f})")
        written.append(_save(fig, folder / f"gauge_{g}.png"))
        plt.close(fig)
    if "run_out" in hz:
        fig, ax = plt.subplots(figsize=(5, 3.6))
        ex = hz["run_out"]["exceedance"]
        ax.step(ex["distance"], ex["probability"], where="post")
        ax.set_xlabel("run-out [m]")
        ax.set_ylabel("P(run-out ≥ d)")
        ax.set_title(f"{title} run-out exceedance")
        written.append(_save(fig, folder / "run_out.png"))
        plt.close(fig)
        fig, ax = plt.subplots(figsize=(5, 4))
        sc = ax.scatter(ok["final_x"], ok["final_y"], c=ok["peak_kinetic_energy"] / 1e3, s=12,
                        cmap="viridis")
        fig.colorbar(sc, ax=ax, label="peak kinetic energy [kJ]")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(f"{title} final positions")
        written.append(_save(fig, folder / "final_positions.png"))
        plt.close(fig)
    return written


def write_comparison_plots(with_df, without_df, folder: str | Path) -> list[Path]:
    """Drapery efficiency: run-out exceedance and per-gauge kinetic energy CDFs with and without."""
    plt = _plt()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    fig, ax = plt.subplots(figsize=(5, 3.6))
    for df, label in ((with_df, "with drapery"), (without_df, "without")):
        ro = np.sort(df[df["status"] == "ok"]["run_out"].to_numpy(dtype=float))
        ro = ro[np.isfinite(ro)]  # blocks that left the model have no run-out
        if ro.size:
            ax.step(ro, 1.0 - np.arange(ro.size) / ro.size, where="post", label=label)
    ax.set_xlabel("run-out [m]")
    ax.set_ylabel("P(run-out ≥ d)")
    ax.legend()
    written.append(_save(fig, folder / "compare_run_out.png"))
    plt.close(fig)
    for g in sorted(set(gauge_names(with_df)) & set(gauge_names(without_df))):
        fig, ax = plt.subplots(figsize=(5, 3.6))
        for df, label in ((with_df, "with drapery"), (without_df, "without")):
            ok = df[(df["status"] == "ok")]
            n = len(ok)
            v = np.sort(ok[ok[f"{g}.crossed"].astype(bool)][f"{g}.kinetic_energy"].to_numpy(dtype=float))
            if v.size:  # exceedance over all releases: a release that never crosses has no energy
                ax.step(v / 1e3, (v.size - np.arange(v.size)) / n, where="post", label=label)
        ax.set_xlabel("kinetic energy [kJ]")
        ax.set_ylabel("P(crosses with E ≥ e)")
        ax.set_title(f"gauge {g}")
        ax.legend()
        written.append(_save(fig, folder / f"compare_gauge_{g}.png"))
        plt.close(fig)
    return written
