"""scripts/seed_spread.py: the same evaluation under several seeds of the particle filter."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from indoornav import Config, ConfigError, load_config

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "seed_spread.py"


def _script():
    spec = importlib.util.spec_from_file_location("seed_spread", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["seed_spread"] = mod
    spec.loader.exec_module(mod)
    return mod


def test_a_seed_replaces_the_seed_and_nothing_else():
    ss = _script()
    base = load_config()
    seeded = ss.with_seed(base, 7)
    assert ss.configured_seed(seeded) == 7
    before, after = base.to_toml().splitlines(), seeded.to_toml().splitlines()
    assert len(before) == len(after)
    changed = [(a, b) for a, b in zip(before, after) if a != b]
    assert changed == [(f"rng_seed = {ss.configured_seed(base)}", "rng_seed = 7")]
    # A variant's own keys stay.
    variant = Config.from_toml("[particle]\nparticles_count = 300\n")
    assert "particles_count = 300" in ss.with_seed(variant, 2).to_toml()


def test_the_configured_seed_runs_first_then_the_small_ones_without_repeats():
    ss = _script()
    assert ss.seeds_to_run(load_config(), 3) == [ss.configured_seed(load_config()), 1, 2]
    one = Config.from_toml("[particle]\nrng_seed = 1\n")
    assert ss.seeds_to_run(one, 3) == [1, 2, 3]


def test_summary_over_seeds():
    ss = _script()
    s = ss.summary([2.0, 4.0, None, 3.0])
    assert s == {"mean": 3.0, "min": 2.0, "max": 4.0, "stdev": 1.0}
    assert ss.summary([None])["mean"] is None
    assert ss.summary([5.0])["stdev"] is None


def test_fewer_than_two_seeds_is_refused(sample_data, capsys):
    ss = _script()
    with pytest.raises(SystemExit):
        ss.main([str(sample_data / "ipin2023-floor0"), "--seeds", "1"])
    assert "at least 2" in capsys.readouterr().err


def test_a_bad_variant_file_names_its_key(tmp_path):
    ss = _script()
    bad = tmp_path / "v.toml"
    bad.write_text("[particle]\nno_such_key_m = 1\n")
    with pytest.raises(ConfigError, match="no_such_key_m"):
        ss.main(["unused", "--config", str(bad)])


def test_on_the_shipped_sample_the_first_seed_is_the_ordinary_run_and_others_differ(sample_data, tmp_path, capsys):
    ss = _script()
    out = tmp_path / "spread.json"
    assert ss.main([str(sample_data / "ipin2023-floor0"), "--protocol", "loo", "--seeds", "2", "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert not out.with_name(out.name + ".tmp").exists()
    first, second = (run["pf"] for run in r["runs"])
    # The configured seed gives the figure pinned for the ordinary run (tests/test_cold_start.py).
    assert first["mean_m"] == pytest.approx(1.5591, abs=1e-3)
    # Another seed draws other particles: another figure, the same coverage.
    assert second["mean_m"] != first["mean_m"] and second["coverage"] == first["coverage"]
    s = r["summary"]["pf"]["mean_m"]
    assert s["min"] <= s["mean"] <= s["max"] and s["max"] - s["min"] == pytest.approx(
        abs(second["mean_m"] - first["mean_m"])
    )
    # Where the spread comes from: the walks that move most, largest first, each scored under every seed.
    moving = r["walks_that_move"]["pf"]
    assert moving and all(len(w["mean_m_by_seed"]) == 2 for w in moving)
    assert [w["range_m"] for w in moving] == sorted((w["range_m"] for w in moving), reverse=True)
    assert moving[0]["range_m"] > 0
    printed = capsys.readouterr().out
    assert "| mean_m |" in printed and f"seed {r['seeds'][1]}" in printed and moving[0]["walk"] in printed
