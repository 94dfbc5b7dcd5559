"""PNG figures of a site prediction (matplotlib, imported on first use, Agg backend).

Each function draws one figure from plain arrays and writes it to ``path``; none of them
computes physics. The layouts follow the paper: time histories and spectra of several runs in
stacked panels with shared axes (Fig. 3 for a parameter study, Fig. 4 for prediction versus
measurement), third-octave levels as steps over the IEC band edges.

Speed: the main job draws nine figures, and matplotlib's ``bbox_inches="tight"`` lays each out
twice (one full draw to measure, one to write), with tick-label extents measured on every pass.
The figures here have fixed margins instead (`_figure`), and legends have fixed places (the
``"best"`` search tests every line point against every place), log-axis tick labels are plain
text (no mathtext) and many-decade axes carry fewer ticks. The ensemble, distance and section
figures are bare `matplotlib.figure.Figure` objects too (pyplot kept every figure open). Measured with
`scripts/bench_main_job.py` on the shared machine at load 17: the Turin main job's ten figures
took 25.3 s before and 9.7 s after (8-11 s against 31-36 s in earlier pairs of runs). The PNGs carry no software
version (``metadata={"Software": None}``), so a run rewrites the same bytes whatever the
matplotlib release.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ._atomic import atomic_path

logger = logging.getLogger(__name__)


def _figure(figsize, *, left=0.12, right=0.97, bottom=0.11, top=0.91, hspace=0.12, **subplots):
    """A figure and its axes with fixed margins (no tight-bbox passes; see the module notes).

    A bare `matplotlib.figure.Figure`, not pyplot: nothing to close, no backend to resolve.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    axes = fig.subplots(**subplots)
    fig.subplots_adjust(left=left, right=right, bottom=bottom, top=top, hspace=hspace)
    return fig, axes


def _title(ax, text: str, **kwargs) -> None:
    """A title at a fixed height: with ``y`` given, matplotlib skips the tick-bbox search that
    places an automatic title on every draw."""
    ax.set_title(text, y=1.0, pad=6, **kwargs)


def _plain_log_ticks(ax, *, x: bool = True, y: bool = True) -> None:
    """Decade labels on log axes as plain text (``1e-09``, ``10``) instead of mathtext; minor
    ticks at 2 and 5 per decade on the frequency (x) axis only, at most 8 decades labelled on y.
    Mathtext layout of every tick label, and the hundreds of tick objects of many-decade axes,
    were the largest costs of the figures."""
    from matplotlib import ticker

    def plain(value, _position):
        return f"{value:g}" if 1e-3 <= abs(value) < 1e4 else f"{value:.0e}"

    for use, axis, minor in ((x, ax.xaxis, True), (y, ax.yaxis, False)):
        if use and axis.get_scale() == "log":
            axis.set_major_locator(ticker.LogLocator(base=10.0, numticks=8 if not minor else 12))
            axis.set_major_formatter(ticker.FuncFormatter(plain))
            axis.set_minor_locator(ticker.LogLocator(base=10.0, subs=(2.0, 5.0), numticks=12)
                                   if minor else ticker.NullLocator())
            axis.set_minor_formatter(ticker.NullFormatter())


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as temporary:
        fig.savefig(temporary, dpi=120, format="png", metadata={"Software": None})
    logger.debug("wrote %s", path)
    return path


def plot_frfs(path, frequency_hz, curves: Mapping[str, np.ndarray], *, title: str,
              ylabel: str = "receptance |H| (m/N)", phase: str = "wrapped",
              legend_outside: bool = False) -> Path:
    """Magnitude (and phase) of complex FRFs against frequency, log-log.

    Parameters
    ----------
    path : str or Path
    frequency_hz : array_like, shape (nf,)
    curves : mapping of label to complex ndarray, shape (nf,)
    title, ylabel : str
    phase : {"wrapped", "unwrapped", "none"}, default: "wrapped"
        The phase panel: in (-180, 180] deg, unwrapped along frequency (for FRFs whose phase
        runs over many cycles, e.g. with distance), or no phase panel.
    legend_outside : bool, default: False
        Put the legend right of the axes, where it covers no curve (many curves).
    """
    if phase not in ("wrapped", "unwrapped", "none"):
        raise ValueError(f"phase must be 'wrapped', 'unwrapped' or 'none', got {phase!r}")
    right = 0.70 if legend_outside else 0.97
    width = 9.5 if legend_outside else 7.0
    if phase == "none":
        fig, ax_mag = _figure((width, 4.5), right=right)
        ax_phase = None
    else:
        fig, (ax_mag, ax_phase) = _figure((width, 6), right=right, nrows=2, ncols=1, sharex=True,
                                          gridspec_kw={"height_ratios": [2, 1]}, bottom=0.09,
                                          top=0.94)
    for label, values in curves.items():
        values = np.asarray(values)
        line, = ax_mag.loglog(frequency_hz, np.abs(values), label=label, lw=1.0)
        if ax_phase is not None:
            angle = np.angle(values)
            angle = np.unwrap(angle) if phase == "unwrapped" else angle
            ax_phase.semilogx(frequency_hz, np.degrees(angle), lw=1.0, color=line.get_color())
    ax_mag.set_ylabel(ylabel)
    _title(ax_mag, title)
    _plain_log_ticks(ax_mag)
    ax_mag.grid(True, which="both", alpha=0.3)
    if legend_outside:
        ax_mag.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.02, 1.0),
                      borderaxespad=0.0)
    else:
        ax_mag.legend(fontsize="small", loc="upper right")  # receptances fall with frequency
    bottom_axes = ax_mag if ax_phase is None else ax_phase
    bottom_axes.set_xlabel("frequency (Hz)")
    if ax_phase is not None:
        if phase == "wrapped":
            ax_phase.set_ylim(-180, 180)
            ax_phase.set_yticks([-180, -90, 0, 90, 180])
            ax_phase.set_ylabel("phase (deg)")
        else:
            ax_phase.set_ylabel("phase, unwrapped (deg)")
        ax_phase.grid(True, which="both", alpha=0.3)
        _plain_log_ticks(ax_phase, y=False)
    return _save(fig, path)


def plot_psds(path, frequency_hz, curves: Mapping[str, np.ndarray], *, title: str,
              ylabel: str, secondary: Mapping[str, np.ndarray] | None = None,
              secondary_ylabel: str | None = None) -> Path:
    """One-sided PSDs against frequency, log-log.

    Parameters
    ----------
    secondary : mapping of label to ndarray, optional
        Curves of another unit (e.g. the roughness PSD in m^2/Hz beside forces in N^2/Hz),
        drawn in a panel of their own below, labelled `secondary_ylabel`.
    """
    if secondary:
        fig, (ax, ax2) = _figure((7, 6.5), nrows=2, ncols=1, sharex=True,
                                 gridspec_kw={"height_ratios": [2, 1]}, bottom=0.08, top=0.94)
    else:
        fig, ax = _figure((7, 4.5))
        ax2 = None
    for label, values in curves.items():
        ax.loglog(frequency_hz, values, label=label, lw=1.0)
    ax.set_ylabel(ylabel)
    _title(ax, title)
    ax.grid(True, which="both", alpha=0.3)
    _plain_log_ticks(ax)
    ax.legend(fontsize="small", ncol=2, loc="lower left")
    if ax2 is not None:
        for label, values in secondary.items():
            ax2.loglog(frequency_hz, values, label=label, lw=1.0, color="0.3")
        ax2.set_ylabel(secondary_ylabel or "")
        ax2.grid(True, which="both", alpha=0.3)
        _plain_log_ticks(ax2)
        ax2.legend(fontsize="small", loc="lower left")
    (ax if ax2 is None else ax2).set_xlabel("frequency (Hz)")
    return _save(fig, path)


def plot_time_histories(path, series: Sequence[tuple[str, np.ndarray, np.ndarray]], *,
                        title: str, ylabel: str = "vertical velocity (mm/s)",
                        scale: float = 1e3, share_y: bool = True, mark_peak: bool = True,
                        peak_label: str = "PPV", peak_unit: str = "mm/s") -> Path:
    """Stacked time histories with a shared time axis (paper Fig. 3a and 4a).

    Parameters
    ----------
    series : sequence of (label, time_s, values)
        Values in SI; multiplied by `scale` for display (default m/s to mm/s).
    share_y : bool, default: True
        One amplitude axis for all panels (a parameter study); False gives each panel its own,
        so that a prediction far below a measurement stays visible.
    mark_peak : bool, default: True
        Mark the peak ``max |v|`` of each panel and print it as ``peak_label value peak_unit``
        (the PPV in mm/s for a velocity history).
    """
    fig, axes = _figure((8, 1.4 + 1.9 * len(series)), nrows=len(series), ncols=1, sharex=True,
                        sharey=share_y, squeeze=False, top=1 - 0.55 / (1.4 + 1.9 * len(series)),
                        bottom=0.5 / (1.4 + 1.9 * len(series)), hspace=0.35)
    for ax, (label, t, values) in zip(axes[:, 0], series):
        shown = scale * np.asarray(values)
        ax.plot(t, shown, lw=0.6)
        if mark_peak and shown.size:
            k = int(np.argmax(np.abs(shown)))
            ax.plot([t[k]], [shown[k]], "o", ms=5, mfc="none", mec="C3")
            ax.annotate(f"{peak_label} {abs(shown[k]):.3g} {peak_unit}", (t[k], shown[k]), xytext=(6, 0),
                        textcoords="offset points", color="C3", fontsize="small", va="center")
        ax.set_ylabel(ylabel, fontsize="small")
        _title(ax, label, fontsize="small", loc="left")
        ax.grid(True, alpha=0.3)
    fig.suptitle(title)
    axes[-1, 0].set_xlabel("time (s)")
    return _save(fig, path)


def plot_spectra(path, series: Sequence[tuple[str, np.ndarray, np.ndarray]], *, title: str,
                 ylabel: str = "velocity amplitude (mm/s)", scale: float = 1e3,
                 f_max_hz: float | None = None) -> Path:
    """Overlaid amplitude spectra on log axes (paper Fig. 3b and 4b).

    The frequency axis starts at the first non-zero bin; bins whose amplitude is zero (outside
    the synthesised band) are left out, since a log axis cannot show them.
    """
    fig, ax = _figure((8, 4.5))
    lowest = np.inf
    for label, f, values in series:
        f, shown = np.asarray(f, float), scale * np.asarray(values, float)
        keep = (f > 0) & (shown > 0)
        if f_max_hz is not None:
            keep &= f <= f_max_hz
        if keep.any():
            lowest = min(lowest, f[keep][0])
        ax.loglog(f[keep], shown[keep], lw=0.7, label=label)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(ylabel)
    _title(ax, title)
    if f_max_hz is not None and np.isfinite(lowest):
        ax.set_xlim(lowest, f_max_hz)
    ax.grid(True, which="both", alpha=0.3)
    _plain_log_ticks(ax)
    ax.legend(fontsize="small", loc="lower left")
    return _save(fig, path)


def plot_band_levels(path, nominal_hz, series: Mapping[str, np.ndarray], *, title: str,
                     ylabel: str = "velocity level (dB re 1e-9 m/s)",
                     incomplete: np.ndarray | None = None,
                     limits: Mapping[str, np.ndarray] | None = None,
                     vdb_axis: bool = False) -> Path:
    """One-third-octave band levels as grouped bars over the nominal band centres.

    NaN levels (bands outside the predicted frequency range) draw no bar but a note; bands in
    `incomplete` (reaching beyond the predicted range: the level is a lower bound) are hatched
    and their tick label starred, as in the report's table. ``limits`` (label -> level per band,
    NaN where a criterion does not apply) are drawn as dashed steps over the bars: the criterion
    curves of `coupling.assessment`. With `vdb_axis` the levels are in dB re 1e-9 m/s and a
    right-hand axis reads them in VdB re 2.54e-8 m/s (1e-6 in/s):
    ``VdB = dB - 20 log10(2.54e-8 / 1e-9) = dB - 28.1``.
    """
    nominal = np.asarray(nominal_hz)
    partial = (np.zeros(nominal.size, dtype=bool) if incomplete is None
               else np.asarray(incomplete, dtype=bool))
    fig, ax = _figure((9, 4.5), bottom=0.17, right=0.90 if vdb_axis else 0.97)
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
    _title(ax, title)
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
    ax.legend(fontsize="small", loc="upper left")
    if vdb_axis:
        from .metrics import REFERENCE_VELOCITY_DB_M_S, REFERENCE_VELOCITY_VDB_M_S

        offset = 20 * np.log10(REFERENCE_VELOCITY_VDB_M_S / REFERENCE_VELOCITY_DB_M_S)
        vdb = ax.secondary_yaxis("right", functions=(lambda db: db - offset, lambda v: v + offset))
        vdb.set_ylabel("velocity level (VdB re 2.54e-8 m/s)")
    return _save(fig, path)


def plot_running_rms(path, series: Sequence[tuple[str, np.ndarray, np.ndarray, np.ndarray]],
                     *, title: str) -> Path:
    """Slow and fast running RMS of each record, mm/s.

    Parameters
    ----------
    series : sequence of (label, time_s, slow_m_s, fast_m_s)
    """
    fig, ax = _figure((8, 4), bottom=0.12)
    for label, t, slow, fast in series:
        line, = ax.plot(t, 1e3 * np.asarray(slow), label=f"{label}, slow (1 s)")
        ax.plot(t, 1e3 * np.asarray(fast), lw=0.6, ls="--", color=line.get_color(),
                label=f"{label}, fast (0.125 s)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("running RMS velocity (mm/s)")
    _title(ax, title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="upper right")
    return _save(fig, path)


# --------------------------------------------------------------------------- spread (issue 15)

def plot_envelope(path, time_s, percentiles_m_s, *, labels: Sequence[str], title: str,
                  example: tuple[str, np.ndarray] | None = None) -> Path:
    """Median of ``|v(t)|`` over realisations with the band between two percentiles shaded.

    Parameters
    ----------
    time_s : array_like, shape (nt,)
    percentiles_m_s : array_like, shape (3, nt)
        Low, median and high percentile of ``|v|`` at each sample, m/s.
    labels : sequence of 3 str
        Their legends.
    example : (label, velocity_m_s), optional
        One realisation drawn underneath.
    """
    low, mid, high = (1e3 * np.asarray(p) for p in percentiles_m_s)
    fig, ax = _figure((9, 4))
    if example is not None:
        ax.plot(time_s, 1e3 * np.asarray(example[1]), lw=0.4, color="0.6", label=example[0])
    ax.fill_between(time_s, low, high, alpha=0.35, color="C0", lw=0,
                    label=f"{labels[0]} to {labels[2]}")
    ax.plot(time_s, mid, color="C0", lw=0.8, label=labels[1])
    ax.set_xlabel("time (s)")
    ax.set_ylabel("velocity (mm/s)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="upper right")
    return _save(fig, path)


def plot_band_spread(path, nominal_hz, percentiles_db, *, labels: Sequence[str], title: str,
                     lines: Mapping[str, np.ndarray] | None = None,
                     ylabel: str = "velocity level (dB re 1e-9 m/s)") -> Path:
    """Band levels as a median with the band between two percentiles shaded, plus lines.

    Parameters
    ----------
    nominal_hz : array_like, shape (nb,)
    percentiles_db : array_like, shape (3, nb)
        Low, median and high percentile of each band level, dB.
    labels : sequence of 3 str
    lines : mapping of label to ndarray, shape (nb,), optional
        Further levels drawn as markers and lines (expected level, a measurement).
    """
    nominal = np.asarray(nominal_hz)
    low, mid, high = (np.asarray(p, dtype=float) for p in percentiles_db)
    x = np.arange(nominal.size)
    fig, ax = _figure((9, 4.5))
    ax.fill_between(x, low, high, step="mid", alpha=0.35, color="C0", lw=0,
                    label=f"{labels[0]} to {labels[2]}")
    ax.step(x, mid, where="mid", color="C0", label=labels[1])
    for k, (label, levels) in enumerate((lines or {}).items()):
        ax.plot(x, levels, marker="os^v"[k % 4], ms=3, lw=0.8, color=f"C{k + 1}", label=label)
    ax.set_xticks(x, [f"{f:g}" for f in nominal], rotation=90, fontsize="small")
    ax.set_xlabel("one-third-octave band, nominal centre (Hz)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    finite = mid[np.isfinite(mid)]
    if finite.size:  # as plot_band_levels: 80 dB below the highest median at most
        ax.set_ylim(max(finite.min() - 10, finite.max() - 80), finite.max() + 10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="lower left")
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
    fig, ax = _figure((7, 4.5))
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
    import matplotlib.tri as mtri
    from matplotlib.patches import Annulus

    xy = np.asarray(points_xy_m, dtype=float).reshape(-1, 2)
    level = np.asarray(level_db, dtype=float)
    x = np.concatenate([xy[:, 0], -xy[:, 0]])
    y = np.concatenate([xy[:, 1], xy[:, 1]])
    z = np.concatenate([level, level])
    fig, ax = _figure((9, 4.5))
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
