"""Benchmark of the mission video and of `tetherkite run` (issue 6).

1. Frames per second of the video pipeline at 640x480 (pybullet render + OpenCV HUD + MP4 and
   WebM encoding) on a recorded run, with one worker and with all cores.
2. Wall time of `tetherkite run` on the default scenario without and with video.

Last line: {"fps_1_worker", "fps_all_workers", "workers", "speedup", "run_s_no_video",
"run_s_video"}. Run: python bench/render.py [--quick]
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


def _run(out: Path, video: bool, scenario: str) -> float:
    cmd = [sys.executable, "-m", "tetherkite", "run", scenario, "--out", str(out), "--no-progress"]
    cmd.append("--video" if video else "--no-video")
    started = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - started
    if proc.returncode not in (0, 1):
        sys.exit(f"{' '.join(cmd)} exited {proc.returncode}:\n{proc.stderr[-3000:]}")
    return wall


def main() -> int:
    from tetherkite.app.video import render_video

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the smoke scenario instead of default")
    args = ap.parse_args()
    scenario = "smoke" if args.quick else "paper-fuzzy"
    workers = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        run_s_no_video = _run(root / "no-video", False, scenario)
        run_s_video = _run(root / "video", True, scenario)
        fps = {}
        for n in (1, workers):
            res = render_video(root / "no-video", out_dir=root / f"v{n}", workers=n, progress=False)
            fps[n] = res.render_fps
            print(
                f"{n} worker(s): {res.frames} frames 640x480 in {res.seconds:.1f} s = "
                f"{res.render_fps:.2f} frames/s ({res.renderer}, webm {res.webm_codec})"
            )
    print(
        f"tetherkite run {scenario}: {run_s_no_video:.1f} s without video, {run_s_video:.1f} s with"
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
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
