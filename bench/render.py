"""Benchmark of the mission video and of `tetherkite run` (issues 6 and 13).

1. Frames per second of the whole video pipeline (pybullet EGL render, backdrop, overlays, HUD,
   I420 conversion, H.264 encoding by PyAV's libx264, poster) on a recorded run, with one render
   worker and with one per core; the time counts from starting the workers to the closed file.
2. Wall time of `tetherkite run` without and with video (the run prints the simulation's and the
   video's wall time separately; this is the whole command's).

Last line: {"fps_1_worker", "fps_all_workers", "workers", "speedup", "run_s_no_video",
"run_s_video", "codec", "video_size"}. Targets (issue 13): fps_all_workers >= 25 at 640x480,
run_s_video <= 2.5 x run_s_no_video on smoke.
Run: python bench/render.py [--scenario smoke] [--video-size 640x480]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _run(out: Path, video: bool, scenario: str, size: str) -> float:
    cmd = [sys.executable, "-m", "tetherkite", "run", scenario, "--out", str(out), "--no-progress"]
    cmd += ["--video", "--video-size", size] if video else ["--no-video"]
    started = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - started
    if proc.returncode not in (0, 1):
        sys.exit(f"{' '.join(cmd)} exited {proc.returncode}:\n{proc.stderr[-3000:]}")
    return wall


def main() -> int:
    from tetherkite.app.video.command import parse_size, render_video

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="smoke", help="the scenario to run and render")
    ap.add_argument("--quick", action="store_true", help="same as --scenario smoke (the default)")
    ap.add_argument("--video-size", default="640x480")
    args = ap.parse_args()
    scenario = "smoke" if args.quick else args.scenario
    width, height = parse_size(args.video_size)
    workers = os.cpu_count() or 1
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        run_s_no_video = _run(root / "no-video", False, scenario, args.video_size)
        run_s_video = _run(root / "video", True, scenario, args.video_size)
        fps = {}
        for n in sorted({1, workers}):
            res = render_video(
                root / "no-video", out_dir=root / f"v{n}", workers=n, progress=False,
                width=width, height=height,
            )  # fmt: skip
            fps[n] = res.render_fps
            rows.append((n, res.frames, res.seconds, res.render_fps, res.renderer, res.codec))
    print(f"video pipeline, {scenario}, {width}x{height}, render + HUD + {rows[0][5]} encode:")
    print(f"{'workers':>7} {'frames':>6} {'seconds':>8} {'frames/s':>9}  renderer")
    for n, frames, seconds, rate, renderer, _ in rows:
        print(f"{n:>7} {frames:>6} {seconds:>8.2f} {rate:>9.2f}  {renderer}")
    print(
        f"tetherkite run {scenario}: {run_s_no_video:.1f} s without video, {run_s_video:.1f} s "
        f"with ({run_s_video / run_s_no_video:.2f}x)"
    )
    print(
        json.dumps(
            {
                "fps_1_worker": round(fps[1], 2),
                "fps_all_workers": round(fps[workers], 2),
                "workers": workers,
                "speedup": round(fps[workers] / fps[1], 2),
                "run_s_no_video": round(run_s_no_video, 1),
                "run_s_video": round(run_s_video, 1),
                "codec": rows[0][5],
                "video_size": f"{width}x{height}",
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
