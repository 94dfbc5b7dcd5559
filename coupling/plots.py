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
