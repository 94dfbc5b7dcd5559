"""The Python example of docs/api.md, run exactly as written, and what it promises."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

REPO = Path(__file__).resolve().parent.parent


def _example() -> str:
    text = (REPO / "docs" / "api.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 1, "docs/api.md should hold one python example"
    return blocks[0]


def test_api_example_runs_and_gives_a_dataset_and_a_dataframe(monkeypatch, capsys):
    monkeypatch.chdir(REPO)  # the example uses paths relative to the repository
    namespace: dict = {}
    exec(compile(_example(), "docs/api.md", "exec"), namespace)
    result, dataset, metrics = namespace["result"], namespace["dataset"], namespace["metrics"]
    assert isinstance(dataset, xr.Dataset) and isinstance(metrics, pd.DataFrame)
    assert list(metrics.index) == list(result.receivers) == ["invert_sensor"]
    # the frame and the dataset hold the result's own numbers, not a copy of a file
    m = result.metrics["invert_sensor"]
    assert metrics.loc["invert_sensor", "ppv_mm_s"] == 1e3 * m.ppv_m_s
    assert metrics.loc["invert_sensor", "ppv_mm_s"] > 0
    velocity = dataset["velocity_m_s"].sel(receiver="invert_sensor").values
    np.testing.assert_array_equal(velocity, result.passages["invert_sensor"].velocity_m_s)
    assert np.max(np.abs(velocity)) == m.ppv_m_s
    np.testing.assert_array_equal(dataset["band_level_vdb"].sel(receiver="invert_sensor"),
                                  m.bands.level_vdb)
    assert namespace["typed"].operation.speed_m_s == dataset.attrs["speed_m_s"]
    assert "invert_sensor" in capsys.readouterr().out


def test_predict_is_exported_from_coupling():
    import coupling
    from coupling import prediction

    assert coupling.predict is prediction.predict
    assert {"predict", "PredictionResult", "run_prediction"} <= set(coupling.__all__)
