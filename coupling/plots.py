"""PNG figures of a site prediction (matplotlib, imported on first use, Agg backend).

Each function draws one figure from plain arrays and writes it to ``path``; none of them
computes physics. The layouts follow the paper: time histories and spectra of several runs in
stacked panels with shared axes (Fig. 3 for a parameter study, Fig. 4 for prediction versus
measurement), third-octave levels as steps over the IEC band edges.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ._atomic import atomic_path

logger = logging.getLogger(__name__)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as temporary:
        fig.savefig(temporary, dpi=120, bbox_inches="tight")
    _pyplot().close(fig)
    logger.info("wrote %s", path)
    return path


def plot_frfs(path, frequency_hz, curves: Mapping[str, np.ndarray], *, title: str,
              ylabel: str = "receptance |H| (m/N)") -> Path:
    """Magnitude and phase of complex FRFs against frequency, log-log.

    Parameters
    ----------
    path : str or Path
    frequency_hz : array_like, shape (nf,)
    curves : mapping of label to complex ndarray, shape (nf,)
    title, ylabel : str
    """
    plt = _pyplot()
    fig, (ax_mag, ax_phase) = plt.subplots(2, 1, sharex=True, figsize=(7, 6),
                                           gridspec_kw={"height_ratios": [2, 1]})
    for label, values in curves.items():
        values = np.asarray(values)
        ax_mag.loglog(frequency_hz, np.abs(values), label=label)
        ax_phase.semilogx(frequency_hz, np.degrees(np.angle(values)), label=label)
    ax_mag.set_ylabel(ylabel)
    ax_mag.set_title(title)
    ax_mag.grid(True, which="both", alpha=0.3)
    ax_mag.legend(fontsize="small")
    ax_phase.set_ylabel("phase (deg)")
    ax_phase.set_xlabel("frequency (Hz)")
    ax_phase.set_ylim(-180, 180)
    ax_phase.grid(True, which="both", alpha=0.3)
    return _save(fig, path)


def plot_psds(path, frequency_hz, curves: Mapping[str, np.ndarray], *, title: str,
              ylabel: str) -> Path:
    """One-sided PSDs against frequency, log-log."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, values in curves.items():
        ax.loglog(frequency_hz, values, label=label)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small", ncol=2)
    return _save(fig, path)


def plot_time_histories(path, series: Sequence[tuple[str, np.ndarray, np.ndarray]], *,
                        title: str, ylabel: str = "vertical velocity (mm/s)",
                        scale: float = 1e3) -> Path:
    """Stacked time histories with shared axes (paper Fig. 3a and 4a).

    Parameters
    ----------
    series : sequence of (label, time_s, values)
        Values in SI; multiplied by `scale` for display (default m/s to mm/s).
    """
    plt = _pyplot()
    fig, axes = plt.subplots(len(series), 1, sharex=True, sharey=True,
                             figsize=(8, 1.2 + 1.8 * len(series)), squeeze=False)
    for ax, (label, t, values) in zip(axes[:, 0], series):
        ax.plot(t, scale * np.asarray(values), lw=0.6)
        ax.set_ylabel(ylabel, fontsize="small")
        ax.set_title(label, fontsize="small", loc="left")
        ax.grid(True, alpha=0.3)
    axes[0, 0].figure.suptitle(title)
    axes[-1, 0].set_xlabel("time (s)")
    return _save(fig, path)


def plot_spectra(path, series: Sequence[tuple[str, np.ndarray, np.ndarray]], *, title: str,
                 ylabel: str = "velocity amplitude (mm/s)", scale: float = 1e3,
                 f_max_hz: float | None = None) -> Path:
    """Overlaid amplitude spectra (paper Fig. 3b and 4b)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for label, f, values in series:
        ax.plot(f, scale * np.asarray(values), lw=0.7, label=label)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    if f_max_hz is not None:
        ax.set_xlim(0, f_max_hz)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return _save(fig, path)


def plot_band_levels(path, nominal_hz, series: Mapping[str, np.ndarray], *, title: str,
                     ylabel: str = "velocity level (dB re 1e-9 m/s)",
                     incomplete: np.ndarray | None = None,
                     limits: Mapping[str, np.ndarray] | None = None) -> Path:
    """One-third-octave band levels as grouped bars over the nominal band centres.

    NaN levels (bands outside the predicted frequency range) draw no bar but a note; bands in
    `incomplete` (reaching beyond the predicted range: the level is a lower bound) are hatched
    and their tick label starred, as in the report's table. ``limits`` (label -> level per band,
    NaN where a criterion does not apply) are drawn as dashed steps over the bars: the criterion
    curves of `coupling.assessment`.
    """
    plt = _pyplot()
    nominal = np.asarray(nominal_hz)
    partial = (np.zeros(nominal.size, dtype=bool) if incomplete is None
               else np.asarray(incomplete, dtype=bool))
    fig, ax = plt.subplots(figsize=(9, 4.5))
    width = 0.8 / max(1, len(series))
    x = np.arange(nominal.size)
    for k, (label, levels) in enumerate(series.items()):
        ax.bar(x + (k - (len(series) - 1) / 2) * width, levels, width=width, label=label)
    stacked = np.array([np.asarray(v, dtype=float) for v in series.values()]).reshape(
        -1, nominal.size)
    finite_rows = np.isfinite(stacked)
    tops = np.where(finite_rows, stacked, -np.inf).max(axis=0, initial=-np.inf)
    marked = partial & np.isfinite(tops)
    if marked.any():
        ax.bar(x[marked], tops[marked], width=0.9, fill=False, hatch="//", edgecolor="0.35",
               linewidth=0.0, label="* band reaches beyond the predicted range (lower bound)")
    ax.set_xticks(x, [f"{f:g}" + ("*" if p else "") for f, p in zip(nominal, partial)],
                  rotation=90, fontsize="small")
    ax.set_xlim(-0.6, nominal.size - 0.4)
    ax.set_xlabel("one-third-octave band, nominal centre (Hz)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    for label, curve in (limits or {}).items():
        ax.step(x, np.asarray(curve, dtype=float), where="mid", ls="--", lw=1.5, label=label)
    finite = np.concatenate([np.asarray(v)[np.isfinite(v)] for v in series.values()])
    if finite.size:
        top = max([finite.max()] + [np.nanmax(c) for c in (limits or {}).values()
                                    if np.isfinite(c).any()])
        ax.set_ylim(max(finite.min() - 10, finite.max() - 80), top + 5)
    bottom = ax.get_ylim()[0]
    for xi in x[~finite_rows.any(axis=0)]:  # no level: say why rather than draw nothing
        ax.text(xi, bottom, " no level: outside the predicted range", rotation=90,
                ha="center", va="bottom", fontsize="x-small", color="0.4")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize="small")
    return _save(fig, path)


def plot_running_rms(path, series: Sequence[tuple[str, np.ndarray, np.ndarray, np.ndarray]],
                     *, title: str) -> Path:
    """Slow and fast running RMS of each record, mm/s.

    Parameters
    ----------
    series : sequence of (label, time_s, slow_m_s, fast_m_s)
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    for label, t, slow, fast in series:
        line, = ax.plot(t, 1e3 * np.asarray(slow), label=f"{label}, slow (1 s)")
        ax.plot(t, 1e3 * np.asarray(fast), lw=0.6, ls="--", color=line.get_color(),
                label=f"{label}, fast (0.125 s)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("running RMS velocity (mm/s)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return _save(fig, path)


# --------------------------------------------------------------------------- surface receivers
# (the receivers between the tunnel and the buildings: docs/prediction.md, "Receivers at the surface")


def plot_level_vs_distance(path, offset_m, series: Mapping[str, np.ndarray], *, title: str,
                           reference: Mapping[str, float] | None = None,
                           ylabel: str = "level (dB re 1e-9 m/s)") -> Path:
    """Levels of a line of receivers against their horizontal offset from the tunnel axis.

    Parameters
    ----------
    path : str or Path
    offset_m : array_like, shape (nr,)
        Horizontal offset of each receiver from the tunnel axis, m.
    series : mapping of label to ndarray, shape (nr,)
        Levels (dB) of each curve (the overall level, selected one-third-octave bands).
    title, ylabel : str
    reference : mapping of label to float, optional
        Levels drawn as horizontal dashed lines (e.g. the invert sensor's), dB.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    x = np.asarray(offset_m, dtype=float)
    for label, values in series.items():
        line, = ax.plot(x, np.asarray(values, dtype=float), marker="o", ms=3, label=label)
    for label, value in (reference or {}).items():
        ax.axhline(float(value), ls="--", lw=1, color="0.4")
        ax.annotate(label, (x.min() if x.size else 0.0, float(value)), textcoords="offset points",
                    xytext=(4, 3), ha="left", fontsize=8, color="0.3")
    ax.set_xlabel("horizontal distance from the tunnel axis (m)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return _save(fig, path)


def plot_section_map(path, points_xy_m, level_db, *, title: str, surface_y_m: float | None,
                     inner_radius_m: float | None = None, lining_thickness_m: float = 0.0,
                     interfaces_y_m: Sequence[float] = (), labels: Mapping[str, tuple[float, float]] | None = None,
                     colorbar_label: str = "level (dB re 1e-9 m/s)") -> Path:
    """A map of the cross-section: levels at its receivers (colour), with the tunnel, the layer
    interfaces, the ground surface and the named receivers drawn. Between the receivers the
    colour is a linear interpolation over their Delaunay triangulation (no physics in between).

    Parameters
    ----------
    path : str or Path
    points_xy_m : array_like, shape (nr, 2)
        Receiver positions, FEM axes (x from the axis, y up from the axis), m; mirrored to x < 0.
    level_db : array_like, shape (nr,)
        Level at each point, dB.
    title : str
    surface_y_m : float or None
        Height of the ground surface above the axis (None: a full space).
    inner_radius_m, lining_thickness_m : float, optional
        The tunnel (None: no tunnel).
    interfaces_y_m : sequence of float
        Heights of the layer interfaces above the axis.
    labels : mapping of name to (x, y), optional
        Receivers to mark and name.
    colorbar_label : str
    """
    plt = _pyplot()
    import matplotlib.tri as mtri
    from matplotlib.patches import Annulus

    xy = np.asarray(points_xy_m, dtype=float).reshape(-1, 2)
    level = np.asarray(level_db, dtype=float)
    x = np.concatenate([xy[:, 0], -xy[:, 0]])
    y = np.concatenate([xy[:, 1], xy[:, 1]])
    z = np.concatenate([level, level])
    fig, ax = plt.subplots(figsize=(9, 4.5))
    finite = np.isfinite(z)
    unique = np.unique(np.round(np.c_[x, y][finite], 6), axis=0)
    scatter = None
    if unique.shape[0] >= 3 and np.ptp(unique[:, 1]) > 0:
        tri = mtri.Triangulation(x[finite], y[finite])
        scatter = ax.tricontourf(tri, z[finite], levels=20, cmap="viridis")
    points = ax.scatter(x[finite], y[finite], c=z[finite], cmap="viridis", edgecolors="k", s=25, zorder=3)
    fig.colorbar(scatter if scatter is not None else points, ax=ax, label=colorbar_label)
    x_span = max(float(np.abs(x).max()) if x.size else 1.0, 1.0)
    if surface_y_m is not None:
        ax.axhline(surface_y_m, color="saddlebrown", lw=2)
        ax.annotate("ground surface", (-x_span, surface_y_m), xytext=(2, 3), textcoords="offset points",
                    fontsize=8, color="saddlebrown")
    for y_interface in interfaces_y_m:
        ax.axhline(y_interface, color="0.3", lw=1, ls="--")
    if inner_radius_m is not None:
        ax.add_patch(Annulus((0.0, 0.0), inner_radius_m + lining_thickness_m, max(lining_thickness_m, 1e-3),
                             color="0.5", zorder=2))
    for name, (px, py) in (labels or {}).items():
        ax.annotate(name, (px, py), xytext=(-4, -10), textcoords="offset points", fontsize=8, zorder=4, ha="right")
    ax.set_aspect("equal")
    ax.set_xlabel("x, horizontal from the tunnel axis (m)")
    ax.set_ylabel("y, up from the tunnel axis (m)")
    ax.set_title(title)
    return _save(fig, path)
