"""Debian's headless Chromium driven by Selenium, for the tests that play videos and reports
the way a user opens them (from file://). Missing packages fail the test, never skip it."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
DRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"


def chromium() -> Iterator:
    """A headless Chromium session that keeps the browser's console log; quit at the end."""
    for path, package in ((CHROMIUM, "chromium"), (DRIVER, "chromium-driver")):
        if not Path(path).is_file():
            pytest.fail(
                f"{path}: expected Debian's {package} for the browser test, got no such file; "
                f"install it: apt-get install -y chromium chromium-driver (.ci/run does)"
            )
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in (
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--autoplay-policy=no-user-gesture-required",
        "--allow-file-access-from-files",
    ):
        opts.add_argument(arg)  # fmt: skip
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    try:
        yield driver
    finally:
        driver.quit()
