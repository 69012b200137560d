"""The mission video plays in a real browser: Debian's headless Chromium (``/usr/bin/chromium``,
driven by Selenium through ``chromedriver``) opens a page from ``file://`` holding a <video> of
the run's ``video.mp4``, which must decode (readyState >= 2, no MediaError), have the rendered
size and play (currentTime advances). A page pointing at a file that is no video must report a
MediaError (the positive control: the error check can fail).

Chromium is installed by ``.ci/run`` (apt-get chromium chromium-driver) when missing; without it
this test fails, it is never skipped."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from tests.app.test_plots_criteria import synthetic_run
from tests.helpers.browser import chromium
from tetherkite.app.video import command as video

pytestmark = pytest.mark.slow

STATE_JS = """const v = document.getElementById('v');
return {ready: v.readyState, error: v.error ? v.error.code : null, w: v.videoWidth,
        h: v.videoHeight, t: v.currentTime, paused: v.paused};"""


@pytest.fixture(scope="module")
def browser():
    yield from chromium()


def _page(folder: Path, src: str) -> Path:
    page = folder / "play.html"
    page.write_text(
        f'<!doctype html><html><body><video id="v" src="{src}" muted playsinline preload="auto">'
        "</video></body></html>",
        encoding="utf-8",
    )
    return page


def _wait(driver, until, deadline_s: float = 30.0) -> dict:
    """Poll the video's state until ``until(state)`` holds or the deadline passes."""
    end = time.monotonic() + deadline_s
    while True:
        state = driver.execute_script(STATE_JS)
        if until(state) or time.monotonic() > end:
            return state
        time.sleep(0.05)


def test_run_video_plays_in_headless_chromium(tmp_path, browser):
    synthetic_run(tmp_path, "smoke", duration=3.0)
    video.render_video(tmp_path, width=320, height=240, fps=25, workers=2, progress=False)
    browser.get(_page(tmp_path, "video.mp4").as_uri())
    state = _wait(browser, lambda s: s["ready"] >= 2 or s["error"] is not None)
    assert state["error"] is None, f"MediaError code {state['error']}"
    assert state["ready"] >= 2, state
    assert (state["w"], state["h"]) == (320, 240)
    browser.execute_script("document.getElementById('v').play();")
    first = _wait(browser, lambda s: not s["paused"] and s["t"] > 0)
    assert not first["paused"], first
    later = _wait(browser, lambda s: s["t"] > first["t"] + 0.3)
    assert later["t"] > first["t"] + 0.3, (first, later)
    assert later["error"] is None


def test_a_file_that_is_no_video_reports_a_media_error(tmp_path, browser):
    (tmp_path / "bogus.mp4").write_bytes(b"\x00\x00\x00\x18ftypisom" + b"not a video" * 100)
    browser.get(_page(tmp_path, "bogus.mp4").as_uri())
    state = _wait(browser, lambda s: s["error"] is not None)
    assert state["error"] is not None, state
    assert state["ready"] < 2
