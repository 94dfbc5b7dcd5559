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


def plot_mesh_convergence(path: str | Path, *, distance_m: np.ndarray, frequency_hz: np.ndarray,
                          levels: list[dict]) -> None:
    """Invert receptance magnitude vs distance per level and frequency, and error vs dofs.

    Parameters
    ----------
    path : str or Path
        Output image.
    distance_m : (nd,) ndarray
    frequency_hz : (nf,) ndarray
    levels : list of dict
        Each with ``label``, ``dofs``, ``invert`` (nf, nd) complex and ``error`` (nf,) relative
        to the finest level (NaN for the finest itself).
    """
    plt = _pyplot()
    nf = len(frequency_hz)
    fig, axes = plt.subplots(1, nf + 1, figsize=(4.2 * (nf + 1), 3.6), constrained_layout=True)
    for i, f in enumerate(frequency_hz):
        ax = axes[i]
        for level in levels:
            ax.semilogy(distance_m, np.abs(level["invert"][i]), label=level["label"])
        ax.set(title=f"{f:g} Hz", xlabel="distance along the invert (m)", ylabel="|H| (m/N)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    ax = axes[-1]
    coarse = [lv for lv in levels if np.all(np.isfinite(lv["error"]))]
    for i, f in enumerate(frequency_hz):
        ax.loglog([lv["dofs"] for lv in coarse], [lv["error"][i] for lv in coarse], "o-", label=f"{f:g} Hz")
    ax.set(title="difference to the finest level", xlabel="free dofs", ylabel="max |H - H_finest| / max |H_finest|")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=120)
    plt.close(fig)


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
