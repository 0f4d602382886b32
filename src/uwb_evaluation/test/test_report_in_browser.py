"""The report in a real browser: Debian's headless Chromium (driven through its chromedriver by
selenium) loads every figure, and the whole page is kept as a screenshot to look at."""

from __future__ import annotations

import base64
import json
import pathlib

import pytest
from PIL import Image
from selenium import webdriver
from selenium.webdriver.chrome.options import Options
from selenium.webdriver.chrome.service import Service

CHROMIUM, CHROMEDRIVER = pathlib.Path("/usr/bin/chromium"), pathlib.Path("/usr/bin/chromedriver")
# Where the latest screenshot stays after the test's temporary folder is gone.
KEPT_SCREENSHOT = pathlib.Path(__file__).resolve().parents[3] / "out" / "test-artifacts" / "report.png"
# As root, Chromium runs only without its sandbox; nothing may reach out of the machine.
CHROMIUM_ARGUMENTS = ("--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                      "--disable-background-networking", "--disable-component-update", "--disable-sync",
                      "--window-size=1400,1000")


@pytest.fixture
def chromium(tmp_path):
    missing = [str(path) for path in (CHROMIUM, CHROMEDRIVER) if not path.is_file()]
    if missing:
        pytest.fail(f"{', '.join(missing)} missing: scripts/setup.sh --test-browser installs chromium and "
                    "chromium-driver")
    options = Options()
    options.binary_location = str(CHROMIUM)
    for argument in (*CHROMIUM_ARGUMENTS, f"--user-data-dir={tmp_path / 'chromium-profile'}"):
        options.add_argument(argument)
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    yield driver
    driver.quit()


def full_page_screenshot(driver) -> bytes:
    """The whole page, not just the window (Chrome DevTools: capture beyond the viewport)."""
    size = driver.execute_cdp_cmd("Page.getLayoutMetrics", {})["cssContentSize"]
    clip = {"x": 0, "y": 0, "width": size["width"], "height": size["height"], "scale": 1}
    shot = driver.execute_cdp_cmd("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True,
                                                             "clip": clip})
    return base64.b64decode(shot["data"])


def test_the_report_shows_every_figure_in_chromium(chromium, util_report, tmp_path):
    chromium.get(util_report.as_uri())  # returns once the page and its images have loaded
    images = chromium.execute_script(
        "return Array.from(document.images, image => [image.getAttribute('src'), image.complete, image.naturalWidth])")
    report = json.loads((util_report.parent / "report.json").read_text())
    named = ([run["figure"] for run in report["runs"]] + [group["figure"] for group in report["groups"].values()]
             + [layout["figure"] for layout in report["layouts"]])
    assert sorted(source for source, _, _ in images) == sorted(named)
    broken = [source for source, complete, width in images if not (complete and width > 0)]
    assert not broken, f"figures that did not load: {broken}"
    assert chromium.title == report["title"]
    screenshot = full_page_screenshot(chromium)
    for path in (tmp_path / "report.png", KEPT_SCREENSHOT):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(screenshot)
    page_height = chromium.execute_script("return document.documentElement.scrollHeight")
    with Image.open(tmp_path / "report.png") as image:
        assert image.height >= page_height > 1000, "the screenshot must hold the whole page"
