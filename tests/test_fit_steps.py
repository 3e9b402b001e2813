"""``indoornav fit-steps``: step-length models fitted per device, stored as TOML and read back unchanged."""

from __future__ import annotations

import json

import numpy as np
import pytest

from indoornav import StepModel, io, pdr
from indoornav.cli import main
from indoornav.commands.fit_steps import model_file_name

from test_survey_synth import Walk


def test_models_are_stored_per_device_and_read_back(sample_data, tmp_path, capsys):
    ipin = sample_data / "ipin2023-floor0"
    out = tmp_path / "models"
    assert main(["fit-steps", str(ipin), "--out", str(out), "--json", str(tmp_path / "m.json")]) == 0
    result = json.loads((tmp_path / "m.json").read_text())
    assert [m["device"] for m in result["models"]] == ["samsung SM-A520F", "samsung SM-G930F"]
    assert result["not_fitted"] == []
    assert sorted(p.name for p in out.iterdir()) == ["samsung_SM-A520F.toml", "samsung_SM-G930F.toml"]
    # The stored model is the fit itself: same parameters, same lengths as fitting in Python.
    recs = [io.read(p) for p in io.list_logs(ipin)]
    fitted = pdr.fit_step_models(recs)
    for m in result["models"]:
        stored = StepModel.from_toml((out / model_file_name(m["device"])).read_text())
        assert stored.device == m["device"]
        assert stored.params == pytest.approx(fitted[m["device"]].params, rel=1e-12)
        f, v, swing = np.array([1.6, 1.9]), np.array([1.0, 1.5]), np.array([3.0, 4.0])
        np.testing.assert_allclose(stored.lengths_m(f, v, swing), fitted[m["device"]].lengths_m(f, v, swing), rtol=1e-12)
        assert 0.4 < float(np.mean(stored.lengths_m(f, v, swing))) < 0.9
    assert "samsung SM-A520F" in capsys.readouterr().out
    assert not [p for p in out.iterdir() if p.name.startswith(".")], "no temporary file left behind"


def test_a_device_without_enough_truth_segments_is_listed_not_fitted(tmp_path, capsys):
    d = Walk([(0.0, 0.0), (0.0, 9.0)]).write_canonical(tmp_path / "short")
    out = tmp_path / "models"
    # No device gets a model: an empty result is an error (exit 2), listed with the reason.
    assert main(["fit-steps", str(d), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "not fitted: synthetic phone:" in err
    assert list(out.iterdir()) == []


def test_model_file_names_are_safe():
    assert model_file_name("samsung SM-A520F") == "samsung_SM-A520F.toml"
    assert model_file_name("../../etc/x") == "etc_x.toml"
    assert model_file_name("  ") == "unknown-device.toml"


def test_locate_uses_a_stored_model(sample_data, tmp_path, capsys):
    """``locate --step-model``: the stored model changes the dead-reckoned track (against the default
    Weinberg model), works for the fused strategies with a site map, and a bad file is a clear error."""
    logs = [str(p) for p in io.list_logs(sample_data / "ipin2023-floor0")]
    test_log, train = logs[2], logs[:2] + logs[3:]
    models = tmp_path / "models"
    assert main(["fit-steps", *train, "--out", str(models)]) == 0
    model_file = str(models / "samsung_SM-G930F.toml")
    site = tmp_path / "site.db"
    assert main(["survey", *train, "--out", str(site), "--quiet"]) == 0
    capsys.readouterr()

    def track(*extra: str) -> np.ndarray:
        out = tmp_path / f"t{len(list(tmp_path.iterdir()))}.csv"
        assert main(["locate", *extra, test_log, "--init", "truth", "--out", str(out)]) == 0
        return np.genfromtxt(out, delimiter=",", names=True)

    default = track("-", "--strategy", "dr")
    stored = track("-", "--strategy", "dr", "--step-model", model_file)
    assert len(default) == len(stored) and not np.allclose(default["x_m"], stored["x_m"])
    fused = track(str(site), "--strategy", "dr+wifi+mm@dr+wifi", "--step-model", model_file)
    assert len(fused) > 0 and np.all(np.isfinite(fused["x_m"]))
    capsys.readouterr()
    bad = tmp_path / "bad.toml"
    bad.write_text("law = 3\n")
    assert main(["locate", "-", test_log, "--strategy", "dr", "--step-model", str(bad), "--out", str(tmp_path / "x.csv")]) == 2
    assert f"--step-model {bad}" in capsys.readouterr().err
