"""``report.md`` of a site prediction: inputs, assumptions, metrics, and links to every output.

The writer formats what the pipeline hands it and computes nothing; every number it prints
carries its unit in the column or key name.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._atomic import atomic_path

logger = logging.getLogger(__name__)


def _is_table(value: Any) -> bool:
    """An array of TOML tables (list of dicts), e.g. the soil layers."""
    return (isinstance(value, (list, tuple)) and len(value) > 0
            and all(isinstance(v, Mapping) for v in value))


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub-flavoured Markdown table; floats in 4 significant digits."""

    def cell(value: Any) -> str:
        if isinstance(value, (float, np.floating)):
            return "-" if not np.isfinite(value) else f"{value:.4g}"
        return str(value).replace("|", "\\|")

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


@dataclass(frozen=True)
class ReportContent:
    """What goes into the report.

    Attributes
    ----------
    title : str
    inputs : mapping of section to mapping of key to value
        The site settings used (keys carry their units).
    assumptions : sequence of str
        Choices not given by the paper or by the user, one sentence each.
    metrics : mapping of record label to mapping of metric (with unit) to value
        Scalar metrics of each record (prediction, measurement, sweep values).
    bands_nominal_hz : ndarray
        Nominal one-third-octave centres, Hz.
    band_levels_db : mapping of record label to ndarray
        Band levels, dB re 1e-9 m/s.
    figures : sequence of (caption, relative path)
    files : sequence of (description, relative path)
    notes : sequence of str, default: ()
        Free paragraphs (warnings raised by the run, provenance of the soil FRF).
    incomplete_bands_hz : sequence of float, default: ()
        Nominal centres of bands that reach beyond the predicted frequency range (marked *).
    soil_tables : sequence of (title, header, rows), default: ()
        What the soil dataset of the run actually is (model, damping used, mesh and timings per
        band), printed as tables under "Soil model used".
    band_note : str, default: ""
        Sentence under the band table saying which averaging time each column refers to.
    sections : sequence of (title, markdown), default: ()
        Further sections after the results, e.g. ``("Assessment", ...)`` of `coupling.assessment`.
    """

    title: str
    inputs: Mapping[str, Mapping[str, Any]]
    assumptions: Sequence[str]
    metrics: Mapping[str, Mapping[str, float]]
    bands_nominal_hz: np.ndarray
    band_levels_db: Mapping[str, np.ndarray]
    figures: Sequence[tuple[str, str]]
    files: Sequence[tuple[str, str]]
    notes: Sequence[str] = field(default_factory=tuple)
    incomplete_bands_hz: Sequence[float] = field(default_factory=tuple)
    soil_tables: Sequence[tuple[str, Sequence[str], Sequence[Sequence[Any]]]] = field(
        default_factory=tuple)
    band_note: str = ""
    sections: Sequence[tuple[str, str]] = field(default_factory=tuple)


def write_report(path, content: ReportContent) -> Path:
    """Write ``report.md``.

    Parameters
    ----------
    path : str or Path
    content : ReportContent

    Returns
    -------
    Path
    """
    out = [f"# {content.title}", ""]
    if content.notes:
        out += [*content.notes, ""]
    out += ["## Results", ""]
    labels = list(content.metrics)
    if labels:
        names = list(dict.fromkeys(k for m in content.metrics.values() for k in m))
        out += [markdown_table(["metric", *labels],
                               [[n, *(content.metrics[l].get(n, float("nan")) for l in labels)]
                                for n in names]), ""]
    if content.band_levels_db:
        band_labels = list(content.band_levels_db)
        marked = set(content.incomplete_bands_hz)
        rows = [[f"{f:g}" + ("*" if f in marked else ""),
                 *(content.band_levels_db[l][i] for l in band_labels)]
                for i, f in enumerate(content.bands_nominal_hz)]
        out += ["One-third-octave band levels (IEC 61260-1 base-10 bands), "
                "dB re 1e-9 m/s (subtract 28.1 dB for VdB re 1e-6 in/s = 2.54e-8 m/s)"
                + (f". {content.band_note}" if content.band_note else ", averaged over the record")
                + ":", "",
                markdown_table(["band (Hz)", *band_labels], rows), ""]
        if marked:
            out += ["\\* the band reaches beyond the predicted frequency range: the predicted "
                    "level is a lower bound.", ""]
        if any(np.isnan(np.asarray(v, dtype=float)).any()
               for v in content.band_levels_db.values()):
            out += ["\\- no level: the band lies wholly outside the predicted frequency range "
                    "(or the record is too short to resolve it), so there is nothing to report.",
                    ""]
    for section_title, body in content.sections:
        out += [f"## {section_title}", "", body, ""]
    if content.figures:
        out += ["## Figures", ""]
        for caption, rel in content.figures:
            out += [f"**{caption}**", "", f"![{caption}]({rel})", ""]
    if content.files:
        out += ["## Data files", "", markdown_table(["file", "content"],
                                                    [[f"[{rel}]({rel})", d]
                                                     for d, rel in content.files]), ""]
    if content.soil_tables:
        out += ["## Soil model used", ""]
        for title, header, rows in content.soil_tables:
            out += [f"**{title}**", "", markdown_table(header, rows), ""]
    out += ["## Inputs", ""]
    for section, values in content.inputs.items():
        scalars = {k: v for k, v in values.items() if not _is_table(v)}
        out += [f"### [{section}]", ""]
        if scalars:
            out += [markdown_table(["key", "value"], [[k, v] for k, v in scalars.items()]), ""]
        for key, value in values.items():
            if _is_table(value):
                header = list(dict.fromkeys(k for row in value for k in row))
                out += [f"`{section}.{key}`, one row each:", "",
                        markdown_table(["#", *header],
                                       [[i, *(row.get(k, "") for k in header)]
                                        for i, row in enumerate(value)]), ""]
    if content.assumptions:
        out += ["## Assumptions", "", *[f"- {a}" for a in content.assumptions], ""]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as temporary:
        temporary.write_text("\n".join(out))
    logger.info("wrote %s", path)
    return path
