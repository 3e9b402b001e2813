"""What a user gets first: `indoornav locate` without a strategy runs `pf` from nothing, on the shipped sample."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from indoornav import io
from indoornav.cli import main


@pytest.fixture(scope="module")
def ilc_site(sample_data, tmp_path_factory):
    logs = [str(p) for p in io.list_logs(sample_data / "ilc2020-site2-F2")]
    site = tmp_path_factory.mktemp("cold") / "site.db"
    assert main(["survey", *logs[:-1], "--out", str(site), "--quiet"]) == 0
    return site, logs[-1]


def test_locate_defaults_to_pf_from_nothing(ilc_site, tmp_path, capsys):
    site, held_out = ilc_site
    out = tmp_path / "t.csv"
    assert main(["locate", str(site), held_out, "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert err.startswith("pf:"), err
    rows = list(csv.DictReader(out.open()))
    assert rows, "an estimate from the first scan on"
    cov = np.array([[float(r["cov_ee_m2"]), float(r["cov_nn_m2"])] for r in rows])
    xy = np.array([[float(r["x_m"]), float(r["y_m"])] for r in rows])
    assert np.all(np.isfinite(xy)) and np.all(cov > 0)
    # Nothing of the truth was given, so every truth point after the first estimate is scored.
    rec = io.read(held_out)
    after_first = int(np.count_nonzero(np.asarray(rec.truth_t_s) >= float(rows[0]["t_s"])))
    assert f"at {after_first} of {len(rec.truth_t_s)} truth points" in err, err
