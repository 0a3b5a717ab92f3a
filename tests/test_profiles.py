"""Robot profiles: the paper's figures, the motion-energy models, user profiles and errors."""

import numpy as np
import pytest

from sarplan.errors import InputError
from sarplan.profiles import G, load_profile


def test_bundled_figures_match_the_paper():
    q, w = load_profile("quadruped"), load_profile("wheeled")
    assert (q.battery_J, q.mass_kg, q.payload_kg, q.max_speed_mps) == (350000, 12.0, 1.0, 0.7)
    assert (w.battery_J, w.mass_kg, w.payload_kg, w.max_speed_mps) == (72000, 6.51, 1.0, 0.4)
    assert (q.power_W.reception, q.power_W.transmission, q.power_W.sensing, q.power_W.idle) == (15.77, 16.72, 76.09, 80.33)
    assert (w.power_W.reception, w.power_W.transmission, w.power_W.sensing, w.power_W.idle) == (4.00, 4.95, 12.00, 0.29)
    assert w.motion.mu == 0.1
    assert q.components_W["lidar_3d_and_slam"] == 56.84


def test_wheeled_flat_metre_is_the_papers_7_4_joules():
    w = load_profile("wheeled")
    e = float(w.motion_energy_J(1.0, 0.0, 1.0))
    assert e == pytest.approx(0.1 * 7.51 * G)
    assert round(e, 1) == 7.4


def test_wheeled_slope_physics_and_no_regeneration():
    w = load_profile("wheeled")
    theta = np.radians(10)
    up = float(w.motion_energy_J(2.0, theta, 0.4))
    assert up == pytest.approx(7.51 * G * (0.1 * np.cos(theta) + np.sin(theta)) * 2.0)
    steep_down = float(w.motion_energy_J(2.0, -np.radians(20), 0.4))
    assert steep_down == 0.0  # gravity beats rolling resistance; nothing recovered


def test_regenerating_profile_recovers_energy(tmp_path):
    w = load_profile("wheeled").model_dump()
    w["motion"]["regen_efficiency"] = 0.5
    from sarplan.profiles import parse_profile

    p = parse_profile(w)
    theta = -np.radians(20)
    force = 7.51 * G * (0.1 * np.cos(theta) + np.sin(theta))
    assert float(p.motion_energy_J(1.0, theta, 0.4)) == pytest.approx(0.5 * force)


def test_quadruped_regression_is_least_squares_of_the_slope_table():
    q = load_profile("quadruped")
    x = np.array([-11.0, -5.3, 0.0, 5.3, 11.0])
    y = np.array([91.01, 122.87, 142.95, 160.35, 203.38])
    slope = ((x - x.mean()) * (y - y.mean())).sum() / ((x - x.mean()) ** 2).sum()
    intercept = y.mean() - slope * x.mean()
    a, b = q.slope_fit()
    assert a == pytest.approx(intercept) and b == pytest.approx(slope)
    # 10 m on a 5 deg slope at 1 m/s: P(5) * 10 s
    assert float(q.motion_energy_J(10.0, np.radians(5), 1.0)) == pytest.approx((a + 5 * b) * 10)


def test_quadruped_speed_scaling_uses_the_speed_table():
    q = load_profile("quadruped")
    a, _ = q.slope_fit()
    # at 0.5 m/s the walking power is 53.26 W instead of 142.95 W
    assert float(q.motion_energy_J(1.0, 0.0, 0.5)) == pytest.approx(a * 53.26 / 142.95 / 0.5)


def test_user_profile_file(tmp_path):
    f = tmp_path / "rover.yaml"
    f.write_text(
        "name: rover\nbattery_J: 1000\nmass_kg: 2\nmax_speed_mps: 1\n"
        "power_W: {reception: 1, transmission: 1, sensing: 1, idle: 1}\n"
        "motion: {model: wheeled_physics, mu: 0.2}\n"
    )
    p = load_profile(f)
    assert p.name == "rover" and float(p.motion_energy_J(1.0, 0.0, 1.0)) == pytest.approx(0.2 * 2 * G)


def test_bad_profile_names_file_and_field(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("name: x\nbattery_J: -5\nmass_kg: 2\nmax_speed_mps: 1\npower_W: {reception: 1, transmission: 1, sensing: 1, idle: 1}\nmotion: {model: wheeled_physics, mu: 0.2}\n")
    with pytest.raises(InputError) as e:
        load_profile(f)
    assert "bad.yaml" in str(e.value) and "battery_J" in str(e.value)
    with pytest.raises(InputError) as e:
        load_profile(tmp_path / "missing.yaml")
    assert "missing.yaml" in str(e.value)


def test_the_documented_example_profile_loads(tmp_path):
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "profiles.md").read_text()
    block = doc.split("## An example")[1].split("```yaml")[1].split("```")[0]
    f = tmp_path / "my-rover.yaml"
    f.write_text(block)
    p = load_profile(f)
    assert p.name == "my-rover" and p.motor_power_W == 40 and p.motion.regen_efficiency == 0.3


@pytest.mark.parametrize("gap", [0.0, 1e-10, 0.009])
def test_slope_table_rows_too_close_for_a_line_are_refused(gap):
    from sarplan.profiles import parse_profile

    data = load_profile("quadruped").model_dump()
    data["motion"]["slope_table_deg_W"] = [[5.0, 160.0], [5.0 + gap, 203.0], [0.0, 143.0]]
    with pytest.raises(InputError, match=r"field 'motion.*slope_table_deg_W.*rows 0 and 1 give"):
        parse_profile(data, source="p.yaml")
    data["motion"]["slope_table_deg_W"] = [[5.0, 160.0], [5.02, 203.0], [0.0, 143.0]]  # 0.02 deg apart: fine
    assert parse_profile(data, source="p.yaml").slope_fit()[1] > 0


# ---- motion.efficiency (wheeled): the battery pays the wheel work over the drive's efficiency ----

def _with_efficiency(eff: float, **motion):
    from sarplan.profiles import parse_profile

    data = load_profile("wheeled").model_dump()
    data["motion"].update(efficiency=eff, **motion)
    return parse_profile(data, source="p.yaml")


def test_efficiency_defaults_to_one_so_existing_profiles_keep_their_numbers():
    w = load_profile("wheeled")
    assert w.motion.efficiency == 1.0
    theta = np.radians([-20.0, 0.0, 7.0])
    same = _with_efficiency(1.0)
    assert np.array_equal(w.motion_energy_J(2.0, theta, 0.4), same.motion_energy_J(2.0, theta, 0.4))


def test_efficiency_divides_the_work_the_battery_pays_and_not_what_gravity_gives_back():
    theta = np.radians(8.0)
    half = _with_efficiency(0.5, regen_efficiency=0.5)
    work = 7.51 * G * (0.1 * np.cos(theta) + np.sin(theta)) * 3.0
    assert float(half.motion_energy_J(3.0, theta, 0.4)) == pytest.approx(work / 0.5)
    down = -np.radians(20.0)
    back = 7.51 * G * (0.1 * np.cos(down) + np.sin(down)) * 3.0  # negative: gravity's work
    assert float(half.motion_energy_J(3.0, down, 0.4)) == pytest.approx(0.5 * back)


def test_efficiency_lowers_the_uphill_speed_the_motor_power_allows():
    theta = np.radians(15.0)
    eff = 0.8
    p = _with_efficiency(eff)
    force = 7.51 * G * (0.1 * np.cos(theta) + np.sin(theta))
    assert float(p.speed_on_grade(theta, 0.4)) == pytest.approx(8.0 * eff / force)
    assert float(p.motion_power_W(theta, p.speed_on_grade(theta, 0.4))) == pytest.approx(8.0)


@pytest.mark.parametrize("bad", [0.0, -0.5, 1.01, 0.001, "0.8", None])
def test_efficiency_out_of_range_is_an_input_error(bad):
    with pytest.raises(InputError, match=r"p\.yaml.*motion.*efficiency"):
        _with_efficiency(bad)


def test_cost_tables_charge_the_efficiency():
    """The planner's arc energies and uphill travel times use the profile's efficiency."""
    from sarplan.costs import arc_costs
    from sarplan.types import Grid

    x = (np.arange(4) + 0.5) * 5.0
    grid = Grid(3, 4, 5.0, np.tile(x * np.tan(np.radians(12.0)), (3, 1)), np.zeros((3, 4), bool))
    base = arc_costs(grid, load_profile("wheeled"), 0.4, 10.0, "physical")
    low = arc_costs(grid, _with_efficiency(0.5), 0.4, 10.0, "physical")
    a, b = grid.cell_of(1, 1), grid.cell_of(1, 2)  # east: uphill 12 deg
    up, down = base.index[(a, b)], base.index[(b, a)]
    assert low.energy_J[up] == pytest.approx(2 * base.energy_J[up])
    assert low.travel_s[up] > base.travel_s[up] * 1.5  # half the power reaches the wheels
    assert low.energy_J[down] == base.energy_J[down] == 0.0  # gravity pays, nothing recovered


def test_the_calibrated_profile_carries_its_real_masses_and_the_fitted_efficiency():
    from sarplan.profiles import bundled_profile_path

    c, w = load_profile(bundled_profile_path("wheeled-calibrated")), load_profile("wheeled")
    assert (c.mass_kg, c.payload_kg) == (w.mass_kg, w.payload_kg)
    assert 0.7 < c.motion.efficiency < 0.9
