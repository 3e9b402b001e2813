from __future__ import annotations

import pytest

import indoornav
from indoornav import ConfigError, load_config
from indoornav.cli import main
from indoornav.config import config_as_dict


def test_defaults_resolve_and_print(capsys):
    assert main(["config"]) == 0
    out = capsys.readouterr().out
    assert "[reader]" in out and "wifi_stale_threshold_s" in out


def test_override_file_changes_one_value(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[reader]\nwifi_stale_threshold_s = 7.5\n")
    assert config_as_dict(load_config(f))["reader"]["wifi_stale_threshold_s"] == 7.5


@pytest.mark.parametrize(
    "text, key",
    [
        ("[reader]\nnot_a_key_s = 1\n", "reader.not_a_key_s"),
        ("[reader]\nwifi_stale_threshold_s = -3\n", "reader.wifi_stale_threshold_s"),
        ("[reader]\nwifi_stale_threshold_s = 'soon'\n", "reader.wifi_stale_threshold_s"),
    ],
)
def test_bad_config_names_the_key(tmp_path, text, key):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_config(f)


def test_bad_config_on_the_command_line_is_one_line_not_a_traceback(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text("[reader]\nnope_s = 1\n")
    assert main(["config", "--config", str(f)]) == 2
    err = capsys.readouterr().err
    assert "reader.nope_s" in err and "Traceback" not in err


def test_config_errors_are_indoornav_errors():
    assert issubclass(ConfigError, indoornav.IndoornavError)
