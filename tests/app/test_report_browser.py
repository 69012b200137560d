"""The run report, ``report.html``, in a real browser, and the results table at 80 columns.

One real `tetherkite run smoke` (320x240 video) with COLUMNS=80 writes the run folder; Debian's
headless Chromium (``/usr/bin/chromium`` through Selenium and ``chromedriver``, as
tests/app/test_video_browser.py) opens its report from ``file://`` and must log no SEVERE entry (no
script error, no missing file), decode and play the video, show the explanation of the instant
the video is seeked to (checked against explain.jsonl itself) and list every criterion of
summary.json. A copy of the folder without the video is rebuilt by `tetherkite report`, and its
slider moves the explanation. `tetherkite check` writes index.html linking the report.

Chromium is installed by ``.ci/run`` (apt-get chromium chromium-driver) when missing; without it
these tests fail, they are never skipped."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.helpers.browser import chromium
from tetherkite.app.report import command as report
from tetherkite.app.run import command as run
from tetherkite.app.run.criteria import format_value

pytestmark = pytest.mark.slow

FPS = 25.0
TIMELINE_JS = """const out = {frame: +document.getElementById('timeline').dataset.frame, grids: {},
  sentences: {}};
for (const a of ['pitch', 'yaw']) {
  if (!document.getElementById(a + '-grid')) continue;
  const g = [];
  for (let i = 0; i < 5; i++) { const row = [];
    for (let j = 0; j < 5; j++)
      row.push(parseFloat(document.getElementById(a + '-' + i + '-' + j).dataset.strength));
    g.push(row); }
  out.grids[a] = g;
  out.sentences[a] = document.getElementById(a + '-sentence').textContent;
}
return out;"""
VIDEO_JS = """const v = document.getElementById('video');
return {ready: v.readyState, error: v.error ? v.error.code : null, t: v.currentTime,
        paused: v.paused};"""


def _tetherkite(*args: str, **env: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "tetherkite", *args]
    return subprocess.run(
        cmd, capture_output=True, text=True, timeout=300, env=dict(os.environ, **env)
    )


@pytest.fixture(scope="module")
def browser():
    yield from chromium()


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """A real `tetherkite run smoke` at COLUMNS=80: its folder and its terminal output."""
    out = tmp_path_factory.mktemp("report") / "smoke"
    proc = _tetherkite(
        "run", "smoke", "--out", str(out), "--video-size", "320x240",
        "--video-fps", str(FPS), COLUMNS="80",
    )  # fmt: skip
    assert proc.returncode in (0, 1), proc.stderr
    return out, proc


def _open(driver, page: Path) -> None:
    driver.get_log("browser")  # drain what earlier pages logged
    driver.get(page.as_uri())


def _severe(driver) -> list[dict]:
    return [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def _poll(fn, until, deadline_s: float = 30.0):
    """Call ``fn()`` until ``until(value)`` holds or the deadline passes; the last value."""
    end = time.monotonic() + deadline_s
    while True:
        value = fn()
        if until(value) or time.monotonic() > end:
            return value
        time.sleep(0.05)


def _expected(run_dir: Path, fps: float) -> list[dict | None]:
    """From explain.jsonl itself: the pitch decision at each frame's time (the record at or
    before it, as the video's HUD), frame 0 at truth.npz's first sample."""
    import numpy as np

    with np.load(run_dir / "truth.npz") as z:
        t0, t1 = float(z["t"][0]), float(z["t"][-1])
    records = [json.loads(x) for x in (run_dir / "explain.jsonl").read_text().splitlines() if x]
    times = np.array([r["t"] for r in records])
    out = []
    for k in range(int((t1 - t0) * fps + 1e-9) + 1):
        j = int(np.searchsorted(times, t0 + k / fps + 1e-9)) - 1
        out.append(records[j]["pitch"] if j >= 0 else None)
    return out


def _two_distinct_frames(expected: list[dict | None]) -> tuple[int, int]:
    """A frame with a pitch decision and the frame whose activations differ most from it."""
    import numpy as np

    k1 = next(k for k, d in enumerate(expected) if d)
    a1 = np.array(expected[k1]["activation"])
    diffs = [np.abs(np.array(d["activation"]) - a1).max() if d else 0.0 for d in expected]
    k2 = int(np.argmax(diffs))
    assert diffs[k2] >= 0.05, f"the smoke run's activations barely move ({diffs[k2]:.3f})"
    return k1, k2


def _assert_shows(state: dict, decision: dict, frame: int) -> None:
    import numpy as np

    assert state["frame"] == frame, state
    shown = np.array(state["grids"]["pitch"])
    assert np.abs(shown - np.array(decision["activation"])).max() <= 0.006, (shown, decision)
    assert state["sentences"]["pitch"] == decision["sentence"]


# ---------------------------------------------------------------------------------------------
# item 5: the results table at 80 columns


def _table_problems(text: str, criteria: list[dict], width: int) -> list[str]:
    """Lines wider than ``width``, and criteria whose value is not printed whole on their row."""
    lines = text.splitlines()
    problems = [f"{len(x)} > {width}: {x!r}" for x in lines if len(x) > width]
    for c in criteria:
        row = [x for x in lines if f" {c['name']} " in x]
        if not row or f" {format_value(c['value'])} " not in row[0]:
            problems.append(f"{c['name']}: value {format_value(c['value'])!r} not whole in {row}")
    return problems


def test_run_prints_a_table_within_80_columns(smoke):
    run_dir, proc = smoke
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["criteria"]
    assert _table_problems(proc.stdout + proc.stderr, summary["criteria"], 80) == []


def test_a_long_note_wraps_and_the_value_stays_whole(smoke, capsys, monkeypatch):
    run_dir, _ = smoke
    summary = json.loads((run_dir / "summary.json").read_text())
    note = "after the settle time of 12.5 s, once the rover reached its goal and the wind settled"
    summary["criteria"].append(
        {"name": "wind_estimate_error_max", "value": [4.5123, 5.88912], "limit": [4.0, 6.0],
         "passed": False, "note": note}
    )  # fmt: skip
    monkeypatch.setenv("COLUMNS", "80")
    run.print_summary(summary, run_dir)
    text = capsys.readouterr().out
    assert _table_problems(text, summary["criteria"], 80) == []
    assert note not in text  # wrapped over several rows ...
    assert "settle time" in text and "wind settled" in text  # ... not cut
    # positive control: the check finds values that do not fit (40 columns cannot hold them)
    monkeypatch.setenv("COLUMNS", "40")
    run.print_summary(summary, run_dir)
    assert _table_problems(capsys.readouterr().out, summary["criteria"], 40)


# ---------------------------------------------------------------------------------------------
# items 4 and 6: report.html in headless Chromium


def test_report_plays_and_follows_the_video(smoke, browser):
    run_dir, _ = smoke
    page = run_dir / "report.html"
    assert page.is_file(), "tetherkite run wrote no report.html"
    summary = json.loads((run_dir / "summary.json").read_text())
    _open(browser, page)
    state = _poll(lambda: browser.execute_script(VIDEO_JS), lambda s: s["ready"] >= 2 or s["error"])
    assert state["error"] is None and state["ready"] >= 2, state
    # every criterion of summary.json, with its value
    rows = browser.execute_script(
        "return [...document.querySelectorAll('#criteria tbody tr')].map(r => "
        "[r.dataset.criterion, r.cells[1].textContent, r.cells[3].textContent]);"
    )
    assert [r[0] for r in rows] == [c["name"] for c in summary["criteria"]]
    for (_, value, result), c in zip(rows, summary["criteria"], strict=True):
        assert value == format_value(c["value"]) and result == ("pass" if c["passed"] else "FAIL")
    assert browser.find_element("tag name", "h1").text == "smoke"
    assert "near goal" in browser.find_element("id", "description").text
    # every plot, loaded
    plots = sorted(p.name for p in (run_dir / "plots").glob("*.png"))
    assert plots
    shown = browser.execute_script(
        "return [...document.images].filter(i => i.complete && i.naturalWidth > 0)"
        ".map(i => i.getAttribute('src'));"
    )
    assert sorted(shown) == [f"plots/{p}" for p in plots]
    # seeking shows that instant's explanation (checked against explain.jsonl)
    expected = _expected(run_dir, FPS)
    k1, k2 = _two_distinct_frames(expected)
    for k in (k1, k2):
        browser.execute_script(f"document.getElementById('video').currentTime = {k / FPS + 0.01};")
        state = _poll(lambda: browser.execute_script(TIMELINE_JS), lambda s, k=k: s["frame"] == k)
        _assert_shows(state, expected[k], k)
    # playing moves the video and the explanation with it
    browser.execute_script("const v = document.getElementById('video'); v.currentTime = 0.5;")
    _poll(lambda: browser.execute_script(TIMELINE_JS), lambda s: s["frame"] == int(0.5 * FPS))
    browser.execute_script("document.getElementById('video').play();")
    first = _poll(lambda: browser.execute_script(VIDEO_JS), lambda s: not s["paused"])
    later = _poll(lambda: browser.execute_script(VIDEO_JS), lambda s: s["t"] > first["t"] + 0.3)
    assert later["t"] > first["t"] + 0.3, (first, later)
    frame = _poll(
        lambda: browser.execute_script(TIMELINE_JS)["frame"], lambda f: f > int(0.5 * FPS) + 5
    )
    assert frame > int(0.5 * FPS) + 5, "the explanation did not follow the playing video"
    assert _severe(browser) == []


def test_report_without_video_is_rebuilt_with_a_slider(smoke, browser, tmp_path):
    run_dir, _ = smoke
    copy = tmp_path / "novideo"
    shutil.copytree(run_dir, copy, ignore=shutil.ignore_patterns("video.*", "poster.png"))
    (copy / "report.html").unlink()
    proc = _tetherkite("report", str(copy))
    assert proc.returncode == 0, proc.stderr
    _open(browser, copy / "report.html")
    assert browser.find_elements("tag name", "video") == []
    assert browser.find_element("id", "no-video").is_displayed()
    expected = _expected(copy, report.DEFAULT_FPS)
    k1, k2 = _two_distinct_frames(expected)
    for k in (k2, k1):
        browser.execute_script(
            "const s = document.getElementById('scrub'); s.value = arguments[0];"
            "s.dispatchEvent(new Event('input'));",
            k / report.DEFAULT_FPS + 0.01,
        )
        _assert_shows(browser.execute_script(TIMELINE_JS), expected[k], k)
    assert _severe(browser) == []


def test_report_refuses_a_folder_that_is_no_run(tmp_path, smoke):
    proc = _tetherkite("report", str(tmp_path))
    assert proc.returncode == 2
    assert f"{tmp_path}: summary.json: expected a run folder holding it" in proc.stderr
    shutil.copy(smoke[0] / "summary.json", tmp_path)
    proc = _tetherkite("report", str(tmp_path))
    assert proc.returncode == 2 and f"{tmp_path}: scenario.toml:" in proc.stderr
    assert not (tmp_path / "report.html").exists()


def test_a_script_error_is_seen_in_the_browser_log(browser, tmp_path):
    """Positive control of the SEVERE check above: a page whose script throws is caught."""
    page = tmp_path / "broken.html"
    page.write_text("<!doctype html><script>null.nothing = 1;</script>", encoding="utf-8")
    _open(browser, page)
    assert _poll(lambda: _severe(browser), bool, 10.0)


def test_check_writes_an_index_linking_each_report(tmp_path, browser):
    out = tmp_path / "check"
    proc = _tetherkite("check", "smoke", "--out", str(out), "--jobs", "1")
    assert proc.returncode in (0, 1), proc.stderr
    (summary_file,) = out.glob("*/summary.json")
    summary = json.loads(summary_file.read_text())
    _open(browser, out / "index.html")
    row = browser.find_element("css selector", 'tr[data-run="smoke"]')
    assert row.find_elements("tag name", "td")[1].text == ("pass" if summary["passed"] else "FAIL")
    row.find_element("link text", "smoke").click()
    _poll(lambda: browser.current_url, lambda u: u.endswith("/report.html"), 10.0)
    assert browser.current_url == (summary_file.parent / "report.html").as_uri()
    assert browser.find_element("tag name", "h1").text == "smoke"
    assert browser.find_elements("tag name", "video") == []  # check runs without video
    assert _severe(browser) == []
