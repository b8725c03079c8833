from pathlib import Path

import pytest

from station.config import StationConfig, load_config
from station.config_schema import describe
from station.errors import ConfigError


def test_defaults_are_the_paper_and_station_values() -> None:
    cfg = load_config()
    assert cfg.scan.view_angles_deg == (0.0, 180.0)
    assert cfg.scan.burst_frames == 10
    assert cfg.platform.baudrate == 115200
    assert cfg.targets.ball_radius == pytest.approx(0.08)


def test_toml_then_overrides_in_order(tmp_path: Path) -> None:
    f = tmp_path / "station.toml"
    f.write_text('[scan]\nburst_frames = 4\n[platform]\nport = "/dev/ttyUSB1"\n')
    cfg = load_config(f, ["scan.burst_frames=6", "targets.ball_radius=0.06"])
    assert cfg.scan.burst_frames == 6
    assert cfg.platform.port == "/dev/ttyUSB1"
    assert cfg.targets.ball_radius == 0.06


def test_bare_word_override_is_a_string() -> None:
    assert load_config(overrides=["platform.port=/dev/ttyACM1"]).platform.port == "/dev/ttyACM1"


def test_resolved_config_round_trips() -> None:
    cfg = load_config(overrides=["scan.view_angles_deg=[0, 90, 180]"])
    again = load_config(base=cfg.to_dict())
    assert again == cfg


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("scan.burst_frame=3", "unknown config key scan.burst_frame"),
        ("skeleton_typo.x=1", "unknown config key skeleton_typo"),
        ("scan.burst_frames=0", "scan.burst_frames is 0; it must be >= 1"),
        ("scan.burst_frames=2.5", "scan.burst_frames must be an integer"),
        ("scan.burst_frames=many", "scan.burst_frames must be an integer"),
        ("targets.ball_radius=-1", "targets.ball_radius is -1"),
        ("platform.axis=Q", "platform.axis is 'Q'; allowed: X"),
        ("rig.camera_position_m=[1, 2]", "rig.camera_position_m needs exactly 3 values"),
        ("scan.return_to_zero=maybe", "scan.return_to_zero must be true or false"),
        ("scan.view_angles_deg=[0, 360.2]", "scan.view_angles_deg[1] is 360.2"),
        ("scan.view_angles_deg=[0, 0.2]", "repeats an angle"),
        ("scan=3", "config section scan must be a table"),
        ("noequals", "must look like section.key=value"),
    ],
)
def test_bad_keys_and_values_are_refused_naming_the_key(override: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_config(overrides=[override])


def test_bad_toml_file_is_named(tmp_path: Path) -> None:
    f = tmp_path / "bad.toml"
    f.write_text("[scan\nburst_frames = 3\n")
    with pytest.raises(ConfigError, match="bad.toml is not valid TOML"):
        load_config(f)
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "missing.toml")


def test_every_key_is_documented() -> None:
    rows = describe(StationConfig)
    assert len(rows) > 20
    assert all(doc for _key, _tp, _default, doc in rows), [r[0] for r in rows if not r[3]]


def test_calibration_root_defaults_to_the_user_data_directory(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    root = load_config().calibration.root_path()
    assert root == tmp_path / "data" / "jujube-station" / "calibrations"
    monkeypatch.delenv("XDG_DATA_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    expected = tmp_path / "home" / ".local" / "share" / "jujube-station" / "calibrations"
    assert load_config().calibration.root_path() == expected


def test_calibration_root_never_follows_the_working_directory(tmp_path: Path) -> None:
    given = load_config(overrides=[f'calibration.root="{tmp_path}/cal"'])
    assert given.calibration.root_path() == tmp_path / "cal"
    home = load_config(overrides=['calibration.root="~/cal"']).calibration.root_path()
    assert home.is_absolute() and home.name == "cal"
    with pytest.raises(ConfigError, match="relative"):
        load_config(overrides=["calibration.root=calibrations"]).calibration.root_path()
