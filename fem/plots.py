"""Figures of the FEM studies (matplotlib imported on first use, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_mesh_convergence", "plot_cross_check"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_mesh_convergence(path: str | Path, *, frequency_hz: np.ndarray, levels: list[dict],
                          default_size_factor: float, order: np.ndarray,
                          budget: dict[str, np.ndarray] | None = None, title: str = "") -> None:
    """Error against size factor per frequency, and the error budget of the default level.

    Parameters
    ----------
    path : str or Path
        Output image.
    frequency_hz : (nf,) ndarray
    levels : list of dict
        Each with ``size_factor``, ``dofs`` and ``error`` (nf,): the largest relative error of
        the level's FRF lines against the (extrapolated) reference.
    default_size_factor : float
        The default level, marked.
    order : (nf,) ndarray
        Observed orders (NaN where none); the median is drawn as a reference slope, with slope 2.
    budget : dict of name to (nf,) ndarray, optional
        Error sources of the default level against frequency (mesh, wavenumber sampling, PML).
    title : str
    """
    from matplotlib.figure import Figure

    panels = 2 if budget else 1
    fig = Figure(figsize=(6.2 * panels, 4.8))
    axes = np.atleast_1d(fig.subplots(1, panels))
    fig.subplots_adjust(left=0.08 if panels == 2 else 0.14, right=0.98, bottom=0.13, top=0.84, wspace=0.28)
    ax = axes[0]
    h = np.array([lv["size_factor"] for lv in levels], dtype=float)
    for i, f in enumerate(frequency_hz):
        error = np.array([lv["error"][i] for lv in levels], dtype=float)
        shown = error > 0
        ax.loglog(h[shown], error[shown], "o-", ms=4, label=f"{f:g} Hz")
    finite = np.array([lv["error"] for lv in levels], dtype=float)
    finite = finite[np.isfinite(finite) & (finite > 0)]
    if finite.size:
        anchor_h, anchor_e = h.max(), float(np.nanmax(finite))
        slopes = [2.0] + ([float(np.nanmedian(order))] if np.any(np.isfinite(order)) else [])
        grid = np.array([h.min(), h.max()])
        for slope, style in zip(slopes, (":", "--")):
            ax.loglog(grid, anchor_e * (grid / anchor_h) ** slope, style, color="0.3", lw=1,
                      label=f"slope {slope:.2g}" + (" (observed median)" if style == "--" else ""))
    ax.axvline(default_size_factor, color="C3", lw=1.2, ls="-.", label=f"default level ({default_size_factor:g})")
    ax.invert_xaxis()
    ax.set_xlabel("size factor h (smaller is finer)")
    ax.set_ylabel("max |H - H_ref| / max |H_ref| (over lines)")
    ax.set_title("error against the extrapolated reference", y=1.0, pad=6)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small", loc="lower left")
    if budget:
        ax = axes[1]
        for name, values in budget.items():
            ax.loglog(frequency_hz, np.maximum(np.asarray(values, float), 1e-12), "o-", ms=4, label=name)
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("relative error of the default level")
        ax.set_title("what limits the default: mesh, wavenumber sampling, PML", y=1.0, pad=6)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small", loc="upper left")
    fig.suptitle(title, fontsize="medium")
    fig.savefig(path, dpi=120, metadata={"Software": None})


def plot_cross_check(frf3, frf25, study_length_m: float, path: str | Path,
                     distances_m: tuple[float, ...] = (0.0, 5.0, 10.0)) -> None:
    """The 3D and 2.5D invert receptances against frequency at a few distances, and their
    largest relative difference over the study area (``scripts/cross_check_3d.py``).

    Parameters
    ----------
    frf3, frf25 : coupling.soil_frf.SoilFRF
        The 3D and the 2.5D datasets (the 3D frequencies must lie in the 2.5D range).
    study_length_m : float
        Distances compared, ``0 .. study_length_m``, m.
    path : str or Path
        Output image.
    distances_m : tuple of float
        Distances of the magnitude curves, m.
    """
    plt = _pyplot()
    f = frf3.frequency_hz
    d = frf3.distance_m[frf3.distance_m <= study_length_m + 1e-9]
    h3 = frf3.invert_at(f, d)
    h25 = frf25.invert_at(f, d)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for k, probe in enumerate(distances_m):
        i = int(np.argmin(np.abs(d - probe)))
        colour = f"C{k}"
        top.semilogy(f, np.abs(h3[:, i]), "o-", ms=3, color=colour, label=f"3D, d = {d[i]:g} m")
        top.semilogy(f, np.abs(h25[:, i]), "--", color=colour, label=f"2.5D, d = {d[i]:g} m")
    top.set_ylabel("|invert receptance| (m/N)")
    top.legend(fontsize=8, ncol=2)
    top.grid(True, which="both", alpha=0.3)
    scale = np.max(np.abs(h25), axis=1)
    bottom.plot(f, 100 * np.max(np.abs(h3 - h25), axis=1) / scale, "k.-", label="max over the study area")
    bottom.plot(f, 100 * np.abs(h3[:, 0] - h25[:, 0]) / np.abs(h25[:, 0]), "C3.-", label="driving point")
    for k, probe in enumerate(distances_m[1:], start=1):
        i = int(np.argmin(np.abs(d - probe)))
        bottom.plot(f, 100 * np.abs(h3[:, i] - h25[:, i]) / np.abs(h25[:, i]), ".-", color=f"C{k}",
                    label=f"at d = {d[i]:g} m, relative to |H2.5D(d)|")
    bottom.axhline(10.0, color="0.5", lw=0.8, ls=":")
    bottom.set_xlabel("frequency (Hz)")
    bottom.set_ylabel("relative difference (%)")
    bottom.set_yscale("log")
    bottom.legend(fontsize=8)
    bottom.grid(True, alpha=0.3)
    fig.suptitle("3D quarter model against the 2.5D model, invert line")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
