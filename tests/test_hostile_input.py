"""Hostile input: every number, encoding, YAML trap, degenerate table and markup string.

Cases are generated: every numeric field of the mission and of a profile meets NaN,
infinities, absurd magnitudes, zero, negatives, text and booleans; every file kind meets
foreign encodings; duplicate keys appear at several depths; names and paths are rich
markup and escape sequences. Each bad case must be an InputError (exit code 2 from the
CLI) naming the file and the field, never a traceback or an "internal error". Borderline
valid values (each limit exactly) must still be accepted.

Most cases call the loaders (fast); the CLI's own paths run in-process through
``sarplan.cli.main`` and a few classes once as a subprocess, as a user runs it.
"""

from __future__ import annotations

import copy
import json
import math
import os
import random
import subprocess
import sys

import pytest
import yaml

from conftest import EXAMPLES, mission_dict
from sarplan import cli, limits
from sarplan.errors import InputError
from sarplan.grid import grid_shape
from sarplan.io import load_json, load_yaml
from sarplan.mission import load_mission, parse_mission
from sarplan.profiles import bundled_profile_path, load_profile, parse_profile

SRC = "m.yaml"
BAD_REALS = [math.nan, math.inf, -math.inf, 1e308, -1.0, 0.0, 1e-300]
BAD_TYPES_FOR_REAL = ["10", "1e3", True, False, [1.0], {"v": 1}]
BAD_INTS = [-1, 0, 10**30, 2**64, 1.0, 1.5, math.nan, math.inf, "3", True, [1]]
BAD_BOOLS = [1, 0, 1.0, "true", "yes", None]


def _in_range(v: float, lo: float, hi: float, lo_open: bool, hi_open: bool) -> bool:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return False
    return (lo < v if lo_open else lo <= v) and (v < hi if hi_open else v <= hi)


def _set(d: dict, path: str, value) -> dict:
    """Set ``path`` (dots; digits index lists) in a copy of ``d``, creating mappings on the way."""
    d = copy.deepcopy(d)
    node, parts = d, path.split(".")
    for part in parts[:-1]:
        node = node[int(part)] if isinstance(node, list) else node.setdefault(part, {})
    last = parts[-1]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return d


# --- mission fields: (field as the message names it, base changes, lo, hi, lo_open, hi_open) ---------
_POLY = {"polygon": [[2.15, 41.38], [2.16, 41.38], [2.16, 41.39]]}
MISSION_REALS = [
    ("epoch_s", {}, limits.MIN_EPOCH_S, limits.MAX_EPOCH_S, False, False),
    ("planning_step_s", {"timing": "continuous"}, limits.MIN_EPOCH_S, limits.MAX_EPOCH_S, False, False),
    ("speed_mps", {}, limits.MIN_SPEED_MPS, limits.MAX_SPEED_MPS, False, False),
    ("err_percent", {}, 0, 100, True, False),
    ("err_fraction", {"err_percent": None}, 0, 1, True, False),
    ("trt_s", {}, 0, limits.MAX_TRT_S, True, False),
    ("area.width_m", {}, limits.MIN_LENGTH_M, limits.MAX_LENGTH_M, False, False),
    ("area.height_m", {}, limits.MIN_LENGTH_M, limits.MAX_LENGTH_M, False, False),
    ("area.cell_size_m", {}, limits.MIN_LENGTH_M, limits.MAX_LENGTH_M, False, False),
    ("area.centre.lat", {"area.centre": {"lat": 41.0, "lon": 2.0}}, -90, 90, False, False),
    ("area.centre.lon", {"area.centre": {"lat": 41.0, "lon": 2.0}}, -180, 180, False, False),
    ("area.polygon.1.0", {"area": _POLY}, -180, 180, False, False),
    ("area.polygon.1.1", {"area": _POLY}, -90, 90, False, False),
    ("start.xy_m.0", {"start": {"xy_m": [5.0, 5.0]}}, -limits.MAX_LENGTH_M, limits.MAX_LENGTH_M, False, False),
    ("start.xy_m.1", {"start": {"xy_m": [5.0, 5.0]}}, -limits.MAX_LENGTH_M, limits.MAX_LENGTH_M, False, False),
    ("start.latlon.0", {"start": {"latlon": [41.0, 2.0]}}, -90, 90, False, False),
    ("start.latlon.1", {"start": {"latlon": [41.0, 2.0]}}, -180, 180, False, False),
    ("base_station.xy_m.0", {"base_station": {"xy_m": [5.0, 5.0]}}, -limits.MAX_LENGTH_M, limits.MAX_LENGTH_M, False, False),
    ("base_station.latlon.0", {"base_station": {"latlon": [41.0, 2.0]}}, -90, 90, False, False),
    ("base_station.latlon.1", {"base_station": {"latlon": [41.0, 2.0]}}, -180, 180, False, False),
    ("fleet.0.speed_mps", {}, limits.MIN_SPEED_MPS, limits.MAX_SPEED_MPS, False, False),
    ("terrain.block_fraction", {}, 0, 1, True, False),
    ("battery.reserve_percent", {}, 0, 100, False, True),
    ("battery.initial_percent", {}, 0, 100, True, False),
    ("radio.reference_distance_m", {}, limits.MIN_LENGTH_M, limits.MAX_LENGTH_M, False, False),
    ("radio.path_loss_exponent", {}, 1, 6, False, False),
    ("radio.radiated_share", {}, 0, 1, False, False),
    ("radio.max_factor", {}, 1, limits.MAX_RADIO_FACTOR, False, False),
    ("solver.time_limit_s", {}, limits.MIN_TIME_LIMIT_S, limits.MAX_TIME_LIMIT_S, False, False),
    ("solver.energy_time_limit_s", {}, limits.MIN_TIME_LIMIT_S, limits.MAX_TIME_LIMIT_S, False, False),
]
MISSION_INTS = [
    ("tfs", {}, 1, limits.MAX_TFS),
    ("trt_epochs", {"trt_s": None}, 1, limits.MAX_TRT_EPOCHS),
    ("max_horizon_epochs", {}, 1, limits.MAX_HORIZON_EPOCHS),
    ("fleet.0.count", {"tfs": 3}, 1, limits.MAX_TFS),
    ("terrain.max_void_fill_cells", {}, 1, limits.MAX_CELLS),
    ("solver.seed", {}, 0, limits.MAX_SEED),
    ("start.cell.0", {"start": {"cell": [0, 0]}}, 0, limits.MAX_CELLS),
]
MISSION_BOOLS = ["battery.return_to_start", "conventions.start_explored", "solver.energy_tiebreak"]


def _mission_with(field: str, base: dict, value) -> dict:
    d = mission_dict()
    for path, v in base.items():
        d = _set(d, path, v)
    d = {k: v for k, v in d.items() if v is not None}
    return _set(d, field, value)


def _assert_names(exc: pytest.ExceptionInfo, source: str, field: str) -> None:
    msg = str(exc.value)
    assert source in msg, msg
    assert f"'{field}'" in msg, msg
    assert "Traceback" not in msg and "internal error" not in msg


def _assert_reason(exc: pytest.ExceptionInfo, value) -> None:
    """NaN and infinities are called what they are, not 'out of range'."""
    if isinstance(value, float) and not math.isfinite(value):
        assert "finite number" in str(exc.value), str(exc.value)
    if isinstance(value, (bool, str, list, dict)):
        assert "(got " in str(exc.value), str(exc.value)


def _bad_cases(fields, values, valid) -> list:
    cases = []
    for spec in fields:
        for v in values:
            if not valid(spec, v):
                cases.append(pytest.param(spec, v, id=f"{spec[0]}={v!r}"))
    return cases


_real_ok = lambda spec, v: _in_range(v, *spec[2:])  # noqa: E731
_int_ok = lambda spec, v: type(v) is int and spec[2] <= v <= spec[3]  # noqa: E731


def refuses_mission_number(spec, value) -> None:
    """The mission with ``spec``'s field (on its base changes) set to ``value`` is refused, naming the
    file, the field and the reason."""
    field, base = spec[0], spec[1]
    with pytest.raises(InputError) as e:
        parse_mission(_mission_with(field, base, value), source=SRC)
    _assert_names(e, SRC, field)
    _assert_reason(e, value)


@pytest.mark.parametrize("spec, value", _bad_cases(MISSION_REALS, BAD_REALS + BAD_TYPES_FOR_REAL, _real_ok))
def test_every_mission_number_is_finite_typed_and_in_range(spec, value):
    refuses_mission_number(spec, value)


@pytest.mark.parametrize("spec, value", _bad_cases(MISSION_INTS, BAD_INTS, _int_ok))
def test_every_mission_integer_is_an_integer_in_range(spec, value):
    field, base = spec[0], spec[1]
    with pytest.raises(InputError) as e:
        parse_mission(_mission_with(field, base, value), source=SRC)
    _assert_names(e, SRC, field)


@pytest.mark.parametrize("field", MISSION_BOOLS)
@pytest.mark.parametrize("value", BAD_BOOLS)
def test_mission_booleans_are_booleans(field, value):
    with pytest.raises(InputError) as e:
        parse_mission(_mission_with(field, {}, value), source=SRC)
    _assert_names(e, SRC, field)


# --- profile fields ------------------------------------------------------------------------------------
def _profile(name: str) -> dict:
    return yaml.safe_load(bundled_profile_path(name).read_text())


PROFILE_REALS = [  # (field, bundled profile it is set on, lo, hi, lo_open, hi_open)
    ("battery_J", "wheeled", 0, limits.MAX_ENERGY_J, True, False),
    ("mass_kg", "wheeled", 0, limits.MAX_MASS_KG, True, False),
    ("payload_kg", "wheeled", 0, limits.MAX_MASS_KG, False, False),
    ("max_speed_mps", "wheeled", limits.MIN_SPEED_MPS, limits.MAX_SPEED_MPS, False, False),
    ("power_W.reception", "wheeled", 0, limits.MAX_POWER_W, False, False),
    ("power_W.transmission", "wheeled", 0, limits.MAX_POWER_W, False, False),
    ("power_W.sensing", "wheeled", 0, limits.MAX_POWER_W, False, False),
    ("power_W.idle", "wheeled", 0, limits.MAX_POWER_W, False, False),
    ("max_climb_deg", "wheeled", 0, 60, True, False),
    ("motor_power_W", "wheeled", limits.MIN_POWER_W, limits.MAX_POWER_W, False, False),
    ("dwell_s", "wheeled", 0, limits.MAX_DWELL_S, False, False),
    ("pose_transition_s", "quadruped", 0, 60, False, False),
    ("components_W.motion_1_mps", "wheeled", 0, limits.MAX_POWER_W, False, False),
    ("motion.mu", "wheeled", 0, limits.MAX_MU, False, False),
    ("motion.regen_efficiency", "wheeled", 0, 1, False, False),
    ("motion.efficiency", "wheeled", limits.MIN_EFFICIENCY, 1, False, False),
    ("motion.table_speed_mps", "quadruped", limits.MIN_SPEED_MPS, limits.MAX_SPEED_MPS, False, False),
    ("motion.slope_table_deg_W.0.0", "quadruped", -90, 90, True, True),
    ("motion.slope_table_deg_W.0.1", "quadruped", 0, limits.MAX_POWER_W, False, False),
    ("motion.speed_table_mps_W.0.0", "quadruped", limits.MIN_SPEED_MPS, limits.MAX_SPEED_MPS, False, False),
    ("motion.speed_table_mps_W.0.1", "quadruped", limits.MIN_POWER_W, limits.MAX_POWER_W, False, False),
]


def _row_path_value(field: str, profile: dict, value):
    """Table cells are set as a whole row (YAML gives rows as lists)."""
    parts = field.split(".")
    if len(parts) == 4:
        row = list(profile["motion"][parts[1]][int(parts[2])])
        row[int(parts[3])] = value
        return ".".join(parts[:3]), row
    return field, value


@pytest.mark.parametrize("spec, value", _bad_cases(PROFILE_REALS, BAD_REALS + BAD_TYPES_FOR_REAL, _real_ok))
def test_every_profile_number_is_finite_typed_and_in_range(spec, value):
    field, name = spec[0], spec[1]
    base = _profile(name)
    path, v = _row_path_value(field, base, value)
    with pytest.raises(InputError) as e:
        parse_profile(_set(base, path, v), source="p.yaml")
    _assert_names(e, "p.yaml", field)
    _assert_reason(e, value)


@pytest.mark.parametrize("field, value", [("power_W.idle", math.nan), ("battery_J", "lots"), ("max_climb_deg", True),
                                          ("motion.mu", math.inf), ("battery_J", 1e308),
                                          # the calibrated figures (docs/physics.md)
                                          ("motion.side_slip", math.nan), ("motion.side_slip", -0.1),
                                          ("max_tilt_deg", 0), ("max_tilt_deg", "30"), ("max_attitude_deg", 91),
                                          ("max_attitude_deg", math.inf), ("move_overhead_s", -1),
                                          ("move_overhead_s", True), ("move_overhead_s", 1e308)])
def test_profile_overrides_in_a_mission_name_the_mission_and_the_override(field, value):
    d = mission_dict()
    d["fleet"][0]["overrides"] = _set(d["fleet"][0]["overrides"], field, value)
    with pytest.raises(InputError) as e:
        parse_mission(d, source=SRC)
    _assert_names(e, SRC, f"fleet.0.overrides.{field}")


# --- derived sizes: horizon and grid --------------------------------------------------------------------
@pytest.mark.parametrize(
    "changes, field",
    [
        ({"trt_s": 1.0e12}, "trt_s"),
        ({"trt_s": (limits.MAX_TRT_EPOCHS + 1) * 10.0}, "trt_s"),  # within trt_s's range, too many epochs
        ({"epoch_s": 0.01, "trt_s": 1000.0}, "trt_s"),  # 100,000 epochs of 10 ms
        ({"trt_s": 5.0}, "trt_s"),  # shorter than one epoch
        ({"max_horizon_epochs": 5}, "max_horizon_epochs"),  # shorter than the TRT (9 epochs)
        ({"epoch_s": math.inf}, "epoch_s"),  # blamed on epoch_s, not trt_s
        ({"epoch_s": 1e-300}, "epoch_s"),
    ],
)
def test_horizon_is_bounded_and_the_right_field_blamed(changes, field):
    with pytest.raises(InputError) as e:
        parse_mission(mission_dict(**changes), source=SRC)
    _assert_names(e, SRC, field)
    assert len(str(e.value)) < 400  # no 300-digit numbers


@pytest.mark.parametrize(
    "area, extra, blamed",
    [
        ({"width_m": 1e6, "height_m": 1e6, "cell_size_m": 0.01}, {}, "area.cell_size_m"),
        ({"width_m": 1e6, "height_m": 1e6}, {"epoch_s": 0.01, "speed_mps": 0.001}, "epoch_s"),
        ({"width_m": 7100, "height_m": 7100}, {}, "area.width_m"),  # 710 x 710 > 500,000 cells
        ({"polygon": [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]}, {}, "area.polygon"),
    ],
)
def test_grid_size_is_refused_up_front_with_the_fields(area, extra, blamed):
    d = mission_dict(area=area, **extra)
    if "polygon" in area:
        d["fleet"][0]["overrides"]["max_speed_mps"] = 1.0
    with pytest.raises(InputError) as e:
        parse_mission(d, source=SRC)
    msg = str(e.value)
    assert SRC in msg and f"'{blamed}'" in msg and f"{limits.MAX_CELLS:,}" in msg, msg
    assert len(msg) < 400


def test_grid_cap_is_exact_and_shrinks_with_more_cost_tables():
    n = limits.MAX_CELLS
    assert grid_shape(n / 500 * 10, 500 * 10, 10) == (500, n // 500)  # exactly at the cap
    with pytest.raises(InputError, match="cells"):
        grid_shape(n / 500 * 10 + 10, 500 * 10, 10)  # one column more
    three = limits.max_cells(3)
    assert three < n and limits.planning_bytes(three, 3) <= limits.MAX_PLAN_BYTES
    assert limits.planning_bytes(n, 1) <= limits.MAX_PLAN_BYTES
    d = mission_dict(area={"width_m": 10.0 * (three // 100 + 1), "height_m": 1000.0}, tfs=3, fleet=[
        {"profile": "wheeled", "count": 1, "overrides": {"max_speed_mps": 1.0}},
        {"profile": "wheeled", "count": 1, "speed_mps": 0.5, "overrides": {"max_speed_mps": 1.0}},
        {"profile": "quadruped", "count": 1, "speed_mps": 0.7},
    ])
    with pytest.raises(InputError, match="3 cost tables"):
        parse_mission(d, source=SRC)
    d["area"]["width_m"] = 10.0 * (three // 100)
    assert parse_mission(d).cost_tables == 3


def test_the_papers_rp_model_is_refused_when_it_would_not_fit():
    big = mission_dict(trt_s=None, trt_epochs=limits.MAX_TRT_EPOCHS, tfs=2, solver={"method": "rp"})
    with pytest.raises(InputError) as e:
        parse_mission(big, source=SRC)
    _assert_names(e, SRC, "solver.method")
    assert "max_horizon_epochs" in str(e.value)
    # 25 cells x 2 robots x horizon: exactly at the limit is accepted
    at = limits.MAX_RP_SIZE // 50
    ok = mission_dict(trt_s=None, trt_epochs=9, tfs=2, solver={"method": "rp"}, max_horizon_epochs=at)
    assert parse_mission(ok).best_effort_horizon_epochs == at
    with pytest.raises(InputError, match="solver.method"):
        parse_mission(mission_dict(trt_s=None, trt_epochs=9, tfs=2, solver={"method": "rp"}, max_horizon_epochs=at + 1))
    assert parse_mission(_set(big, "solver.method", "milp")).spec.solver.method == "milp"


def test_borderline_values_are_accepted():
    m = parse_mission(mission_dict(trt_s=None, trt_epochs=limits.MAX_TRT_EPOCHS,
                                   max_horizon_epochs=limits.MAX_HORIZON_EPOCHS))
    assert m.trt_epochs == limits.MAX_TRT_EPOCHS
    assert parse_mission(mission_dict(trt_s=limits.MAX_TRT_EPOCHS * 10.0)).trt_epochs == limits.MAX_TRT_EPOCHS
    assert parse_mission(mission_dict(trt_s=10.0)).trt_epochs == 1  # exactly one epoch
    assert len(parse_mission(mission_dict(tfs=limits.MAX_TFS)).fleet) == limits.MAX_TFS
    edge = parse_mission(mission_dict(
        epoch_s=limits.MIN_EPOCH_S, trt_s=None, trt_epochs=9, speed_mps=limits.MIN_SPEED_MPS,
        area={"width_m": limits.MIN_LENGTH_M, "height_m": 50, "cell_size_m": 10},
        err_percent=100, battery={"reserve_percent": 0, "initial_percent": 100},
        radio={"path_loss_exponent": 6, "radiated_share": 1, "max_factor": limits.MAX_RADIO_FACTOR,
               "reference_distance_m": limits.MAX_LENGTH_M},
        solver={"time_limit_s": limits.MAX_TIME_LIMIT_S, "energy_time_limit_s": limits.MIN_TIME_LIMIT_S,
                "seed": limits.MAX_SEED},
        start={"xy_m": [-0.0, 5]}, base_station={"xy_m": [limits.MAX_LENGTH_M, -limits.MAX_LENGTH_M]},
    ))
    assert edge.cell_size_m == 10
    assert parse_mission(mission_dict(epoch_s=limits.MAX_EPOCH_S, trt_s=None, trt_epochs=1, speed_mps=0.4,
                                      fleet=[{"profile": "wheeled"}], area={"width_m": 50, "height_m": 50,
                                                                            "cell_size_m": 10}))
    assert parse_mission(mission_dict(area={"centre": {"lat": 90, "lon": -180}, "width_m": 50, "height_m": 50}))
    p = _profile("quadruped")
    p.update(max_climb_deg=60, payload_kg=0, motor_power_W=limits.MIN_POWER_W)
    assert parse_profile(p).max_climb_deg == 60


def test_planning_at_the_longest_trt_still_answers():
    """A TRT exactly at the maximum is planned, and so is its best effort (4 x TRT) when ERR is out of reach."""
    from sarplan.fleet import plan_mission

    result = plan_mission(parse_mission(mission_dict(trt_s=None, trt_epochs=limits.MAX_TRT_EPOCHS, tfs=2)))
    assert result.answer is not None and result.answer.fleet_size == 1
    assert result.answer.outcome.plan.mission_epochs <= limits.MAX_TRT_EPOCHS
    d = mission_dict(trt_s=None, trt_epochs=limits.MAX_TRT_EPOCHS, tfs=1)
    d["fleet"][0]["overrides"]["battery_J"] = 2000.0  # a few cells' worth: ERR never met
    result = plan_mission(parse_mission(d))
    # ERR is out of reach at any horizon: no earliest-ERR best effort, the most coverage by TRT instead
    assert result.answer is None and result.best_effort is None and result.max_coverage is not None
    assert result.max_coverage.outcome.plan.mission_epochs <= limits.MAX_TRT_EPOCHS
    assert result.mission.best_effort_horizon_epochs <= limits.MAX_HORIZON_EPOCHS


# --- reading: encodings, YAML traps, non-mappings --------------------------------------------------------
MISSION_TEXT = (EXAMPLES / "paper-50m-wheeled.yaml").read_text()
PROFILE_TEXT = bundled_profile_path("wheeled").read_text()


def _encodings(text: str) -> list:
    rng = random.Random(8)
    latin = text.replace("name:", "# caf\u00e9 \u00a9\nname:", 1)
    return [
        pytest.param(text.encode("utf-16"), "UTF-16", id="utf-16-bom"),
        pytest.param(text.encode("utf-16-le"), "UTF-16", id="utf-16-le"),
        pytest.param(text.encode("utf-32"), "UTF-32", id="utf-32"),
        pytest.param(latin.encode("latin-1"), "0xe9", id="latin-1"),
        pytest.param(latin.encode("cp1252"), "UTF-8", id="cp1252"),
        pytest.param(bytes(rng.randrange(128, 256) for _ in range(300)), "UTF-8", id="random-high-bytes"),
        pytest.param(bytes(rng.randrange(256) for _ in range(300)) + b"\xff", "UTF-8", id="random-bytes"),
        pytest.param(text.encode() + b"\xc3", "UTF-8", id="truncated-utf8"),
    ]


@pytest.mark.parametrize("data, hint", _encodings(MISSION_TEXT))
def test_mission_files_that_are_not_utf8(tmp_path, data, hint):
    f = tmp_path / "enc.yaml"
    f.write_bytes(data)
    with pytest.raises(InputError) as e:
        load_mission(f)
    msg = str(e.value)
    assert str(f) in msg and "not UTF-8 text" in msg and hint in msg, msg


@pytest.mark.parametrize("data, hint", _encodings(PROFILE_TEXT))
def test_profile_files_that_are_not_utf8(tmp_path, data, hint):
    f = tmp_path / "enc-profile.yaml"
    f.write_bytes(data)
    with pytest.raises(InputError) as e:
        load_profile(f)
    assert str(f) in str(e.value) and "not UTF-8 text" in str(e.value)
    m = tmp_path / "m.yaml"
    m.write_text(MISSION_TEXT.replace("profile: wheeled", f"profile: {f.name}"))
    with pytest.raises(InputError) as e:
        load_mission(m)
    assert str(f) in str(e.value) and "fleet.0.profile" in str(e.value) and str(m) in str(e.value)


@pytest.mark.parametrize("data", [b"\xff\xfe{\x00}\x00", b'{"a": 1, "a": 2}', b'{"a": NaN}', b'{"a": Infinity}',
                                  b'{"a": -Infinity}', b"[1, 2]", b'"text"', b"{not json", b"[" * 100000])
def test_json_reader_for_plan_files(tmp_path, data):
    f = tmp_path / "plan.json"
    f.write_bytes(data)
    with pytest.raises(InputError) as e:
        load_json(f, "plan file")
    assert str(f) in str(e.value)
    f.write_text('{"a": [1, 2.5, {"b": null}]}')
    assert load_json(f, "plan file") == {"a": [1, 2.5, {"b": None}]}


def test_utf8_with_bom_and_yaml12_numbers_are_read(tmp_path):
    f = tmp_path / "bom.yaml"
    f.write_bytes("\ufeff".encode() + MISSION_TEXT.replace("trt_s: 90", "trt_s: 9e1").encode())
    m = load_mission(f)
    assert m.spec.trt_s == 90.0 and m.trt_epochs == 9


def _emit(obj, dup: tuple, path: tuple = (), indent: int = 0) -> list[str]:
    """Block YAML of ``obj`` with the key at ``dup`` written twice (scalars and flow lists as JSON)."""
    sp, lines = " " * indent, []
    for key, value in obj.items():
        for _ in range(2 if path + (key,) == dup else 1):
            if isinstance(value, dict) and value:
                lines += [f"{sp}{key}:"] + _emit(value, dup, path + (key,), indent + 2)
            elif isinstance(value, list) and value and isinstance(value[0], dict):
                lines.append(f"{sp}{key}:")
                for i, item in enumerate(value):
                    sub = _emit(item, dup, path + (key, i), indent + 4)
                    lines += [f"{sp}  - {sub[0].lstrip()}"] + sub[1:]
            else:
                lines.append(f"{sp}{key}: {json.dumps(value)}")
    return lines


MISSION_DUPS = [("tfs",), ("area", "width_m"), ("fleet", 0, "profile"), ("fleet", 0, "overrides"),
                ("fleet", 0, "overrides", "max_speed_mps"), ("battery", "reserve_percent"),
                ("conventions", "moves"), ("area",)]
PROFILE_DUPS = [("name",), ("power_W", "idle"), ("motion", "model"), ("motion", "mu"), ("components_W", "motion_1_mps")]


@pytest.mark.parametrize("dup", MISSION_DUPS, ids=lambda p: ".".join(map(str, p)))
def test_duplicate_keys_in_a_mission_are_errors(tmp_path, dup):
    f = tmp_path / "dup.yaml"
    f.write_text("\n".join(_emit(mission_dict(), dup)) + "\n")
    with pytest.raises(InputError) as e:
        load_mission(f)
    field = ".".join(map(str, dup))
    _assert_names(e, str(f), field)
    assert "duplicate key on line" in str(e.value)
    f.write_text("\n".join(_emit(mission_dict(), ())) + "\n")  # the same file without the duplicate loads
    assert load_mission(f).spec.tfs == 10


@pytest.mark.parametrize("dup", PROFILE_DUPS, ids=lambda p: ".".join(map(str, p)))
def test_duplicate_keys_in_a_profile_are_errors(tmp_path, dup):
    f = tmp_path / "dup-profile.yaml"
    f.write_text("\n".join(_emit(_profile("wheeled"), dup)) + "\n")
    with pytest.raises(InputError) as e:
        load_profile(f)
    _assert_names(e, str(f), ".".join(map(str, dup)))


def test_merge_keys_may_override_without_being_duplicates(tmp_path):
    f = tmp_path / "merge.yaml"
    text = MISSION_TEXT.replace("start:\n  cell: [0, 0]", "start: &s\n  cell: [0, 0]", 1)
    f.write_text(text + "base_station: {<<: *s, cell: [1, 1]}\n")
    assert load_mission(f).spec.base_station.cell == (1, 1)
    f.write_text(text + "base_station: {<<: *s, cell: [1, 1], cell: [2, 2]}\n")
    with pytest.raises(InputError, match="'base_station.cell': duplicate key"):
        load_mission(f)


@pytest.mark.parametrize(
    "text, needle",
    [
        ("- 1\n- 2\n", "not a list"),
        ("just text\n", "not a text"),
        ("42\n", "not a number"),
        ("", "empty"),
        ("# only a comment\n", "empty"),
        ("~\n", "mapping"),
        ("a: 1\n---\nb: 2\n", "single document"),
        ("a: !!python/object:os.system x\n", "not valid YAML"),
        ("area: [unclosed\n", "not valid YAML"),
        ("a: " + "[" * 50000 + "]" * 50000 + "\n", "nested too deeply"),
        ("tab:\n\t- 1\n", "not valid YAML"),
        ("name: a\x00b\n", "not UTF-8 text"),
        ("name: a\x07b\n", "not valid YAML"),
        ("start_time: 2026-13-45T10:00:00+01:00\n", "a value cannot be read"),  # a timestamp YAML cannot build
        ("day: 2026-02-30\n", "a value cannot be read"),
    ],
)
def test_non_mapping_and_broken_documents(tmp_path, text, needle):
    for loader, what in ((load_mission, "mission"), (load_profile, "profile")):
        f = tmp_path / f"{what}.yaml"
        f.write_text(text)
        with pytest.raises(InputError) as e:
            loader(f)
        assert str(f) in str(e.value) and needle in str(e.value), str(e.value)


def test_alias_bombs_are_checked_in_linear_time(tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 40)]
    f = tmp_path / "bomb.yaml"
    f.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError) as e:
        load_mission(f)
    assert "more problems not listed" in str(e.value) and len(str(e.value).splitlines()) <= 21


def test_a_file_too_large_is_refused_before_parsing(tmp_path):
    import sarplan.io as sio

    f = tmp_path / "big.yaml"
    f.write_text(MISSION_TEXT)
    with pytest.raises(InputError, match="larger than 100 bytes"):
        sio.read_text_file(f, "mission file", max_bytes=100)
    assert load_yaml(f, "mission file")["tfs"] == 10


# --- degenerate tables -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "table_field, rows, needle",
    [
        ("slope_table_deg_W", [[5.0, 100.0], [5.0, 120.0]], "same slope"),
        ("slope_table_deg_W", [[5.0, 100.0]] * 5, "same slope"),
        ("slope_table_deg_W", [[-11.0, 91.0], [0.0, 143.0], [11.0, 203.0], [0.0, 150.0]], "rows 1 and 3"),
        ("slope_table_deg_W", [[0.0, 143.0]], "at least 2"),
        ("speed_table_mps_W", [[1.0, 143.0], [1.0, 150.0]], "same speed"),
        ("speed_table_mps_W", [[0.5, 53.0], [1.0, 143.0], [0.5, 60.0]], "rows 0 and 2"),
        ("speed_table_mps_W", [[1.0, 143.0]], "at least two"),
    ],
)
def test_degenerate_tables_are_refused_before_any_fit(tmp_path, table_field, rows, needle):
    p = _profile("quadruped")
    p["motion"][table_field] = rows
    f = tmp_path / "bad-table.yaml"
    f.write_text(yaml.safe_dump(p))
    with pytest.raises(InputError) as e:
        load_profile(f)
    _assert_names(e, str(f), f"motion.{table_field}")
    assert needle in str(e.value)


def test_speed_table_must_grow_with_speed_when_the_motors_cap_the_speed():
    p = _profile("quadruped")
    p["motion"]["speed_table_mps_W"] = [[0.5, 150.0], [1.0, 142.95], [2.0, 211.22]]
    with pytest.raises(InputError) as e:
        parse_profile(p, source="p.yaml")
    assert "motion.speed_table_mps_W" in str(e.value) and "grow with the speed" in str(e.value)
    del p["motor_power_W"]
    assert parse_profile(p).motor_power_W is None


def test_bad_profile_table_prints_nothing_on_stdout_with_json(tmp_path):
    p = _profile("quadruped")
    p["motion"]["slope_table_deg_W"] = [[3.0, 100.0]] * 4
    (tmp_path / "flat.yaml").write_text(yaml.safe_dump(p))
    m = tmp_path / "m.yaml"
    m.write_text(MISSION_TEXT.replace("profile: wheeled", "profile: flat.yaml"))
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "plan", str(m), "--json"], capture_output=True, text=True)
    assert r.returncode == 2 and r.stdout == ""
    assert "slope_table_deg_W" in r.stderr and "fleet.0.profile" in r.stderr and "Traceback" not in r.stderr


# --- profile not found ------------------------------------------------------------------------------------
@pytest.mark.parametrize("gi", [0, 1])
def test_missing_profile_names_the_mission_and_the_field(tmp_path, gi):
    fleet = [{"profile": "wheeled", "count": 1, "overrides": {"max_speed_mps": 1.0}},
             {"profile": "wheeled", "count": 1, "overrides": {"max_speed_mps": 1.0}}]
    fleet[gi]["profile"] = "hovercraft.yaml"
    with pytest.raises(InputError) as e:
        parse_mission(mission_dict(tfs=2, fleet=fleet), source=SRC, base_dir=tmp_path)
    _assert_names(e, SRC, f"fleet.{gi}.profile")
    assert "hovercraft.yaml" in str(e.value)


# --- markup and escape sequences -------------------------------------------------------------------------
MARKUP = ["oops [/bold] name", "[link=http://x]y[/link]", "[bold red]loud", "a [/] b", "\\[x] \\", ":warning: x",
          "[#ff0000 on blue]c"]


def run_main(monkeypatch, capsys, *argv) -> tuple[int, str, str]:
    """``sarplan ARGV`` in-process: (exit code, stdout, stderr)."""
    monkeypatch.setattr(sys, "argv", ["sarplan", *argv])
    with pytest.raises(SystemExit) as e:
        cli.main()
    cap = capsys.readouterr()
    return e.value.code, cap.out, cap.err


@pytest.mark.parametrize("name", MARKUP)
def test_markup_in_names_prints_as_text(tmp_path, monkeypatch, capsys, name):
    p = _profile("wheeled")
    p["name"] = name
    (tmp_path / "prof.yaml").write_text(yaml.safe_dump(p))
    m = tmp_path / "m.yaml"
    m.write_text(yaml.safe_dump(_set(mission_dict(name=name), "fleet.0.profile", "prof.yaml")))
    for argv in (("plan", str(m), "--time-limit", "5"), ("terrain", str(m)), ("profiles", str(tmp_path / "prof.yaml"))):
        code, out, err = run_main(monkeypatch, capsys, *argv)
        assert code == 0, (argv, err)
        if argv[0] == "profiles":  # the name column folds a long name over lines of its cell
            column = "".join(line.split("│")[1].strip() for line in out.splitlines() if line.startswith("│"))
            assert name.replace(" ", "") in column.replace(" ", ""), (argv, out)
        else:
            assert name in out, (argv, out)
        assert "\x1b]8;" not in out and "internal error" not in err


def test_markup_and_escapes_in_paths_and_errors_print_as_text(tmp_path, monkeypatch, capsys):
    folder = tmp_path / "dir [/bold] [link=http://x]y[/link]"  # '/' makes folders: the path still reads so
    folder.mkdir(parents=True)
    missing = folder / "m\x1b[31m.yaml"
    code, out, err = run_main(monkeypatch, capsys, "plan", str(missing))
    assert code == 2 and str(missing).replace("\x1b", "\\x1b") in err and "\x1b" not in err
    m = folder / "m.yaml"
    m.write_text(MISSION_TEXT)
    outdir = folder / "out\x1b[2J"
    code, out, err = run_main(monkeypatch, capsys, "plan", str(m), "--out", str(outdir))
    assert code == 0, err
    assert "\x1b" not in out and f"wrote {folder}/out\\x1b[2J/plan.json" in out


@pytest.mark.parametrize("name", ["red \x1b[31m x", "nul \x00", "bell \x07", "rtl \u202e evil", "nl \n x"])
def test_control_characters_in_names_are_refused(name):
    with pytest.raises(InputError) as e:
        parse_mission(mission_dict(name=name), source=SRC)
    _assert_names(e, SRC, "name")
    p = _profile("wheeled")
    p["name"] = name
    with pytest.raises(InputError) as e:
        parse_profile(p, source="p.yaml")
    _assert_names(e, "p.yaml", "name")


# --- command-line options, checked before solving --------------------------------------------------------
@pytest.fixture
def no_solving(monkeypatch):
    import sarplan.fleet

    def boom(*a, **k):
        raise AssertionError("the planner ran although an option was bad")

    monkeypatch.setattr(sarplan.fleet, "plan_mission", boom)


def _out_cases(tmp_path) -> list[tuple[str, str]]:
    f = tmp_path / "a-file"
    f.write_text("x")
    return [("", "empty"), ("   ", "empty"), (str(f), "not a folder"), (str(f / "sub"), "cannot write"),
            ("/proc/sarplan-x", "cannot write"), ("/proc/self/x/y", "cannot write"), ("/proc/self", "cannot write"),
            (str(tmp_path / ("n" * 300)), "cannot write")]


def test_unusable_out_is_refused_before_solving(tmp_path, monkeypatch, capsys, no_solving):
    ex = str(EXAMPLES / "paper-50m-wheeled.yaml")
    for value, needle in _out_cases(tmp_path):
        code, out, err = run_main(monkeypatch, capsys, "plan", ex, "--out", value)
        assert code == 2 and "--out" in err and needle in err, (value, err)
        assert "internal error" not in err and out == ""


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_out_folder_is_refused(tmp_path, monkeypatch, capsys, no_solving):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    code, _, err = run_main(monkeypatch, capsys, "plan", str(EXAMPLES / "paper-50m-wheeled.yaml"), "--out", str(ro))
    assert code == 2 and "--out" in err


def test_a_refused_out_leaves_no_folders_behind(tmp_path, monkeypatch, capsys):
    m = tmp_path / "m.yaml"
    assert "cell: [0, 0]" in MISSION_TEXT
    m.write_text(MISSION_TEXT.replace("cell: [0, 0]", "cell: [40, 0]"))
    new = tmp_path / "a" / "b"
    code, _, err = run_main(monkeypatch, capsys, "plan", str(m), "--out", str(new))
    assert code == 2 and "start" in err  # the start cell is outside the grid: found while planning
    assert not (tmp_path / "a").exists()


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "-1", "0", "1e-300", "1e308", "-0"])
def test_time_limit_must_be_finite_and_positive(monkeypatch, capsys, no_solving, value):
    code, out, err = run_main(monkeypatch, capsys, "plan", str(EXAMPLES / "paper-50m-wheeled.yaml"),
                              "--time-limit", value)
    assert code == 2 and "--time-limit" in err and "internal error" not in err and out == ""


# --- each class once as the user runs it -------------------------------------------------------------------
@pytest.mark.parametrize(
    "content, args, needle",
    [
        (MISSION_TEXT.encode("utf-16"), (), "not UTF-8"),
        (MISSION_TEXT.replace("tfs: 10", "tfs: 10\ntfs: 3").encode(), (), "'tfs': duplicate key"),
        (MISSION_TEXT.replace("tfs: 10", "tfs: true").encode(), (), "'tfs'"),
        (MISSION_TEXT.replace("epoch_s: 10", "epoch_s: .inf").encode(), (), "'epoch_s'"),
        (MISSION_TEXT.replace("trt_s: 90", "trt_s: 1.0e12").encode(), (), "'trt_s'"),
        (MISSION_TEXT.encode(), ("--time-limit", "nan"), "--time-limit"),
        (MISSION_TEXT.encode(), ("--out", ""), "--out"),
    ],
)
def test_cli_exits_2_with_one_clear_line(tmp_path, content, args, needle):
    f = tmp_path / "m.yaml"
    f.write_bytes(content)
    r = subprocess.run([sys.executable, "-m", "sarplan.cli", "plan", str(f), *args], capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr and "Traceback" not in r.stderr + r.stdout and "internal error" not in r.stderr
    if needle.startswith("'") or "UTF" in needle:
        assert str(f) in r.stderr
