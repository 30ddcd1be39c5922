"""Games from files: ``MinLQGParams.to_file`` / ``from_file`` (TOML and JSON), their round trip for
every preset, one message per malformed field (naming the file and the field), and ``--game FILE``
in the commands."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from minlqg_env.params import PRESETS, MinLQGParams, preset

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@pytest.mark.parametrize("suffix", ["toml", "json"])
@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_round_trips(name, suffix, tmp_path):
    params = preset(name)
    path = params.to_file(tmp_path / f"{name}.{suffix}")
    back = MinLQGParams.from_file(path)
    assert back == params
    for a, b in zip(back.types, params.types, strict=True):
        np.testing.assert_array_equal(a.R, b.R)  # bit for bit, not approximately
    # the file is read back by the standard parser as the documented keys
    text = path.read_text()
    data = tomllib.loads(text) if suffix == "toml" else json.loads(text)
    assert set(data) == {"horizon", "destinations", "fractions", "initial_mean", "initial_cov", "types"}
    assert len(data["types"]) == params.k and all(set(t) == {"A", "B", "sigma", "Q", "R", "M"} for t in data["types"])


def test_a_hand_written_file_with_scalars(tmp_path):
    path = tmp_path / "g.toml"
    path.write_text(
        "horizon = 2.0\ndestinations = [-10.0, 10.0]\ninitial_mean = 0.3\ninitial_cov = 1.0\n\n"
        "[[types]]\nA = 0.1\nB = 0.2\nsigma = 1.5\nQ = 10\nR = 5\nM = 500\n"
    )
    assert MinLQGParams.from_file(path) == MinLQGParams.paper(Q=10.0)


def test_an_awkward_float_round_trips_exactly(tmp_path):
    params = MinLQGParams.paper(Q=0.1 + 0.2, sigma=1e-7, horizon=1 / 3)
    assert MinLQGParams.from_file(params.to_file(tmp_path / "g.toml")) == params


_GOOD = {
    "horizon": 2.0,
    "destinations": [[-10.0], [10.0]],
    "fractions": [0.6, 0.4],
    "initial_mean": [0.3],
    "initial_cov": [[1.0]],
    "types": [
        {"A": 0.1, "B": 0.2, "sigma": 1.5, "Q": 0.1, "R": 5.0, "M": 500.0},
        {"A": 0.1, "B": 0.2, "sigma": 2.0, "Q": 10.0, "R": 5.0, "M": 500.0},
    ],
}


def _with(path: str, value):
    d = json.loads(json.dumps(_GOOD))
    keys = path.split(".")
    target = d
    for key in keys[:-1]:
        target = target[int(key)] if key.isdigit() else target[key]
    if value is _DELETE:
        del target[keys[-1]]
    else:
        target[keys[-1]] = value
    return d


_DELETE = object()

MALFORMED = [
    # (what to change, value, expected text in the message)
    ("horizon", -1.0, "horizon: horizon must be"),
    ("horizon", "two", "horizon: horizon must be"),
    ("destinations", [[1.0], [1.0]], "destinations: destinations must be distinct"),
    ("destinations", [[1.0, 2.0]], "destinations: destinations must be an (l, n) array"),
    ("destinations", [], "destinations: there must be at least one destination"),
    ("fractions", [0.5, 0.6], "fractions: fractions must sum to 1"),
    ("fractions", [1.0], "fractions: fractions must have one entry per type"),
    ("fractions", [1.2, -0.2], "fractions: fractions must be non-negative"),
    ("initial_mean", [0.0, 1.0], "initial_mean: initial_mean must be a scalar or a vector"),
    ("initial_cov", -1.0, "initial_cov: initial_cov must be symmetric positive semi-definite"),
    ("types.1.A", [[1.0, 0.0]], "types[1].A: A must be a scalar or a square"),
    ("types.1.B", "x", "types[1].B: B must be"),
    ("types.0.sigma", 0.0, "types[0].sigma: sigma must be invertible"),
    ("types.1.Q", -1.0, "types[1].Q: Q must be symmetric positive semi-definite"),
    ("types.1.R", 0.0, "types[1].R: R must be symmetric positive definite"),
    ("types.0.M", [[1.0, 2.0], [3.0, 4.0]], "types[0].M: M must be a scalar or a 1x1 matrix"),
    ("types.1.M", _DELETE, "types[1] must have exactly the fields"),
    ("types.0.P", 1.0, "types[0] must have exactly the fields"),
    ("types", [], "types must be a non-empty list"),
    ("types", _DELETE, "a game needs 'types'"),
    ("speed", 1.0, "unknown game field(s) ['speed']"),
]


@pytest.mark.parametrize("suffix", ["toml", "json"])
@pytest.mark.parametrize(
    ("field", "value", "expected"), MALFORMED, ids=[f"{m[0]}-{i}" for i, m in enumerate(MALFORMED)]
)
def test_every_malformed_field_has_its_own_message(field, value, expected, suffix, tmp_path):
    data = _with(field, value)
    path = tmp_path / f"bad.{suffix}"
    if suffix == "json":
        path.write_text(json.dumps(data))
    else:
        path.write_text(_loose_toml(data))
    with pytest.raises(ValueError) as exc:
        MinLQGParams.from_file(path)
    message = str(exc.value)
    assert message.startswith(f"game file {path}: "), message
    assert expected in message, message


def test_the_messages_are_all_different(tmp_path):
    messages = set()
    for i, (field, value, _) in enumerate(MALFORMED):
        path = tmp_path / f"bad{i}.json"
        path.write_text(json.dumps(_with(field, value)))
        with pytest.raises(ValueError) as exc:
            MinLQGParams.from_file(path)
        messages.add(str(exc.value).split(": ", 1)[1])
    assert len(messages) == len(MALFORMED)


def _loose_toml(data: dict) -> str:
    """TOML of a possibly malformed game (strings and any shapes), for the error tests."""

    def value(v):
        return json.dumps(v)  # numbers, strings and lists of them are valid TOML in JSON spelling

    lines = [f"{k} = {value(v)}" for k, v in data.items() if k != "types" or not v]
    for t in data.get("types", []):
        lines += ["[[types]]", *(f"{k} = {value(v)}" for k, v in t.items())]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    ("name", "text", "expected"),
    [
        ("g.yaml", "", "unknown format '.yaml'; use .toml or .json"),
        ("g.toml", "horizon = = 2", "not valid TOML"),
        ("g.json", "{horizon: 2", "not valid JSON"),
        ("g.json", "[1, 2]", "must hold an object of game fields, got list"),
    ],
)
def test_unreadable_files(name, text, expected, tmp_path):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(ValueError, match="game file .*" + expected.replace("(", r"\(").replace("[", r"\[")):
        MinLQGParams.from_file(path)


def test_a_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="game file .*nothing.toml: no such file"):
        MinLQGParams.from_file(tmp_path / "nothing.toml")


def test_to_file_refuses_an_unknown_suffix(tmp_path):
    with pytest.raises(ValueError, match="unknown format '.txt'"):
        preset("paper").to_file(tmp_path / "g.txt")
    assert not list(tmp_path.iterdir())
