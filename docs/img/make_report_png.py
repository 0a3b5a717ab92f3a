"""Regenerate docs/img/report.png, the README's screenshot of report.html.

Plans the README's example (examples/paper-terrain-tibidabo-wheeled.yaml, deterministic work
limit) into a temporary folder and photographs its report.html in headless chromium through
Selenium (Debian's ``chromium`` and ``chromium-driver``, as tests/test_report_html.py uses):

    PYTHONPATH=src .venv/bin/python docs/img/make_report_png.py
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples/paper-terrain-tibidabo-wheeled.yaml"
OUT = ROOT / "docs/img/report.png"
VIEWPORT = (1000, 1157)  # px: the page's summary, map and legend
WORK_LIMIT = 2000  # the same plan on any machine
CHROMIUM, DRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync")


def main() -> None:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    work = Path(tempfile.mkdtemp(prefix="sarplan-report-png-"))
    try:
        subprocess.run([sys.executable, "-m", "sarplan.cli", "plan", str(EXAMPLE), "--out", str(work),
                        "--work-limit", str(WORK_LIMIT), "--quiet"], check=True, stdout=subprocess.DEVNULL)
        opts = webdriver.ChromeOptions()
        opts.binary_location = CHROMIUM
        for flag in FLAGS + (f"--window-size={VIEWPORT[0]},{VIEWPORT[1]}", f"--user-data-dir={work / 'profile'}"):
            opts.add_argument(flag)
        driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
        try:
            driver.get((work / "report.html").as_uri())
            inner = driver.execute_script("return [window.innerWidth, window.innerHeight];")
            size = driver.get_window_size()  # the window is larger than the page's viewport by its frame
            driver.set_window_size(size["width"] + VIEWPORT[0] - inner[0], size["height"] + VIEWPORT[1] - inner[1])
            time.sleep(1.0)  # the inline script draws the map
            driver.save_screenshot(str(OUT))
        finally:
            driver.quit()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(OUT)


if __name__ == "__main__":
    main()
