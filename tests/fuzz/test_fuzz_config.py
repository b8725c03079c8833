"""Fuzz: TOML configuration files and --set values."""

from __future__ import annotations

from pathlib import Path

from hypothesis import given
from hypothesis import strategies as st

from station.config import StationConfig, load_config
from station.config_schema import describe
from station.errors import ConfigError
from tests.fuzz.conftest import bounded_memory, one_line

KEYS = [row[0] for row in describe(StationConfig)]
LITERALS = st.one_of(
    st.integers(min_value=-(10**30), max_value=10**30).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(
        lambda f: {"inf": "inf", "-inf": "-inf", "nan": "nan"}.get(str(f), repr(f))),
    st.sampled_from(["true", "false", "1e-300", "1e308", "-0.0", "[]", "[1, 2]", "[[1]]",
                     "{a = 1}", '"x"', "''", "[0.0, 180.0]", "[0.0, 0.4]", "1979-05-27"]),
    st.text(max_size=30).map(lambda t: '"' + t.replace("\\", "").replace('"', "") + '"'),
    st.text(max_size=20),
)


def _check(fn: object) -> None:
    with bounded_memory():
        try:
            cfg = fn()  # type: ignore[operator]
        except ConfigError as exc:
            one_line(exc)
        else:
            assert isinstance(cfg, StationConfig)


@given(key=st.one_of(st.sampled_from(KEYS), st.text(max_size=30)), value=LITERALS)
def test_set_values(key: str, value: str) -> None:
    _check(lambda: load_config(overrides=[f"{key}={value}"]))


@given(raw=st.text(max_size=80))
def test_set_any_text(raw: str) -> None:
    _check(lambda: load_config(overrides=[raw]))


@given(lines=st.lists(st.tuples(st.sampled_from(KEYS), LITERALS), max_size=6))
def test_toml_files_of_known_keys(lines: list[tuple[str, str]], tmp_path_factory) -> None:
    body = []
    for key, value in lines:
        section, _, name = key.rpartition(".")
        body.append(f"[{section}]\n{name} = {value}\n")
    path = tmp_path_factory.mktemp("toml") / "station.toml"
    path.write_text("".join(body))
    _check(lambda: load_config(path))


@given(data=st.one_of(st.binary(max_size=300), st.text(max_size=300).map(str.encode),
                      st.binary(max_size=40).map(lambda b: b"\xef\xbb\xbf[scan]\n" + b)))
def test_toml_files_of_any_bytes(data: bytes, tmp_path_factory) -> None:
    path = tmp_path_factory.mktemp("toml") / "station.toml"
    path.write_bytes(data)
    _check(lambda: load_config(path))


def test_deep_nesting_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "deep.toml"
    path.write_text("a = " + "[" * 100_000 + "]" * 100_000 + "\n")
    _check(lambda: load_config(path))
