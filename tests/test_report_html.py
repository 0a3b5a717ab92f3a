"""report.html in a real headless browser (Debian's chromium + chromium-driver through
Selenium): no console error, the slider grows the coverage, the numbers shown match
plan.json; the page needs no network. And ``sarplan report`` re-renders a finished run, or
refuses bad input with exit 2."""

from __future__ import annotations

import json
import re
import shutil
import tempfile
from pathlib import Path

import pytest

from report_runs import sarplan, shared_run

CHROMIUM, DRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--window-size=1100,1400")


@pytest.fixture(scope="module")
def browser():
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed (pip install -e '.[test]')")
    from selenium.webdriver.chrome.service import Service

    if not (CHROMIUM.exists() and DRIVER.exists()):
        _install_browser()
    if not (CHROMIUM.exists() and DRIVER.exists()):
        pytest.skip("no browser: chromium and chromium-driver are not installed and could not be "
                    "(the test installs them with apt-get where it can run it, as .ci/run does)")
    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    profile = tempfile.mkdtemp(prefix="sarplan-chromium-")
    for flag in FLAGS + (f"--user-data-dir={profile}",):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(str(DRIVER)), options=opts)
    yield driver
    driver.quit()
    shutil.rmtree(profile, ignore_errors=True)


def _install_browser() -> None:
    """Debian's chromium and chromium-driver, where apt-get exists and may be run (as root)."""
    import os
    import subprocess

    if not shutil.which("apt-get") or os.geteuid() != 0:
        return
    for cmd in (["apt-get", "update", "-q"], ["apt-get", "install", "-y", "-q", "chromium", "chromium-driver"]):
        try:
            subprocess.run(cmd, capture_output=True, timeout=900, check=True)
        except (OSError, subprocess.SubprocessError):
            return


def _errors(driver) -> list:
    return [e for e in driver.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]


def _slide(driver, slider, value: int) -> None:
    driver.execute_script("arguments[0].value = arguments[1];"
                          "arguments[0].dispatchEvent(new Event('input'));", slider, value)


@pytest.mark.parametrize("which", ["placed", "abstract"])
def test_report_page_in_a_browser(browser, which):
    _, out, doc = shared_run(which)
    page = (out / "report.html").read_text()
    assert not re.search(r"""(src|href)=["']?(https?:)?//""", page), "the page fetches something from the network"
    browser.get((out / "report.html").as_uri())
    assert _errors(browser) == []
    s, plan = doc["summary"], doc["plan"]
    find = lambda i: browser.find_element("id", i)  # noqa: E731
    assert find("fleet-size").text == str(s["fleet_size"])
    assert find("mission-time").text == f"{s['mission_time_s']:.1f} s"
    assert find("explored-final").text == f"{100 * s['explored_fraction']:.1f} %"
    slider, label = find("time"), find("coverage-label")
    assert int(label.get_attribute("data-cells")) == plan["coverage"][-1]
    seen = []
    for value in (0, int(slider.get_attribute("max")) // 2, int(slider.get_attribute("max"))):
        _slide(browser, slider, value)
        step = int(label.get_attribute("data-step"))
        cells = int(label.get_attribute("data-cells"))
        assert cells == plan["coverage"][step]
        shown = browser.execute_script("return document.querySelectorAll('#map rect[visibility=visible]').length")
        assert shown == cells  # the explored cells drawn are those counted
        seen.append(cells)
    assert seen[0] < seen[-1] and seen == sorted(seen)  # the slider grows the coverage
    rows = browser.find_elements("css selector", "#fleet-table tbody tr")
    assert len(rows) == len(s["per_fleet_size"])
    assert f"{s['step_s']:.6g} s" in find("conventions").text
    assert _errors(browser) == []


@pytest.fixture
def run_copy(tmp_path):
    path, out, _ = shared_run("abstract")
    shutil.copytree(out, tmp_path / "run")
    return path, tmp_path / "run"


def test_report_command_rerenders_a_finished_run(run_copy):
    mission, run = run_copy
    (run / "report.html").unlink()
    (run / "map.png").write_bytes(b"old")
    r = sarplan("report", run, "--mission", mission, "--json", "--quiet")
    assert r.returncode == 0, r.stderr
    written = json.loads(r.stdout)["written"]
    doc = json.loads((run / "plan.json").read_text())
    assert {str(Path(p).relative_to(run)) for p in written} == set(doc["files"]) - {
        "plan.json", "paths.csv", "coverage.csv"}
    assert (run / "report.html").is_file() and (run / "map.png").read_bytes()[:4] == b"\x89PNG"
    assert r.stderr == ""


@pytest.mark.parametrize("damage,expected", [
    ("no plan.json", "plan.json: missing"),
    ("not json", "plan.json: not valid JSON"),
    ("bad field", "field 'plan.mission_epochs'"),
    ("other mission", "field 'mission.name'"),
    ("tampered route", "invalid: plan.robots.0.legs.0"),
])
def test_report_command_refuses_bad_input(run_copy, damage, expected):
    mission, run = run_copy
    plan = run / "plan.json"
    if damage == "no plan.json":
        plan.unlink()
    elif damage == "not json":
        plan.write_text(plan.read_text()[:100])
    elif damage == "bad field":
        doc = json.loads(plan.read_text())
        doc["plan"]["mission_epochs"] = "seven"
        plan.write_text(json.dumps(doc))
    elif damage == "tampered route":  # well-formed, but not a true plan: not drawn
        doc = json.loads(plan.read_text())
        doc["plan"]["robots"][0]["legs"][0][2] += 7  # jumps to a cell that is not a neighbour
        plan.write_text(json.dumps(doc))
    else:
        mission = Path(__file__).resolve().parents[1] / "examples/paper-50m-quadruped.yaml"
    r = sarplan("report", run, "--mission", mission, "--quiet")
    assert r.returncode == 2, r.stdout + r.stderr
    assert expected in r.stderr and "Traceback" not in r.stderr
