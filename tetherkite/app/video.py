"""`tetherkite video RUN_DIR`: render a recorded run headless to ``video.mp4`` and ``video.webm``.

The frames are rebuilt from ``truth.npz`` (the simulator's state at every control tick) and
``explain.jsonl`` (the fuzzy decisions, for the HUD), not from a live simulation, so a run can
be rendered again at another size or frame rate. Frames are rendered in parallel worker
processes, each with its own pybullet client (``tetherkite.app.video_scene``), over ordered chunks
of frames; the parent only encodes. MP4 is ``mp4v`` (the opencv wheel has no H.264); WebM is
VP9 when the wheel's FFmpeg can write it, VP8 otherwise (a note says so).
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

CHUNK = 6  # frames per task: small enough to keep both cores busy to the end


@dataclass
class VideoResult:
    """What was written, and how fast."""

    files: list[Path]
    frames: int
    fps: float
    size: tuple[int, int]
    workers: int
    renderer: str
    webm_codec: str
    seconds: float
    notes: list[str] = field(default_factory=list)

    @property
    def render_fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else math.inf


def frame_count(duration: float, fps: float) -> int:
    """Frames for a recording of ``duration`` seconds: one at t = 0 and one every 1/fps after."""
    return int(math.floor(duration * fps + 1e-9)) + 1


_VP9: bool | None = None


def vp9_available() -> bool:
    """Whether this opencv build writes VP9 WebM (checked once by writing a tiny file)."""
    global _VP9
    if _VP9 is None:
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "probe.webm")
            writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"VP90"), 10, (64, 48))
            ok = writer.isOpened()
            if ok:
                writer.write(np.zeros((48, 64, 3), np.uint8))
            writer.release()
            _VP9 = ok and os.path.getsize(path) > 0
    return _VP9


# ---------------------------------------------------------------------------------------------
# what each frame shows, computed in the parent (cheap) and shipped to the workers


def _load_explain(path: Path) -> tuple[np.ndarray, list[Any]]:
    if not path.is_file():
        return np.zeros(0), []
    times, records = [], []
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.strip():
            rec = json.loads(line)
            times.append(float(rec.get("t", math.nan)))
            records.append(rec.get("pitch"))
    return np.asarray(times), records


def _run_settings(run_dir: Path, truth: dict[str, np.ndarray]) -> dict[str, Any]:
    """T_eq, alpha_eq, the tension band and the drone variant from the run's scenario.toml."""
    from tetherkite.app.criteria import tension

    fallback = {
        "t_eq": float(np.median(tension(truth))) or 1.0,
        "alpha_eq": math.radians(70.0),
        "band": None,
        "variant": "paper",
        "notes": [],
    }
    file = run_dir / "scenario.toml"
    if not file.is_file():
        fallback["notes"].append("no scenario.toml: T_eq taken as the median tension")
        return fallback
    from tetherkite.app.scenario import load_scenario

    s = load_scenario(file)
    ctrl = s.mission.controller
    return {
        "t_eq": float(ctrl.T_eq),
        "alpha_eq": float(ctrl.alpha_eq),
        "band": s.expect.tension_band,
        "variant": s.world.drone.variant,
        "notes": [],
    }


def build_frames(run_dir: Path, fps: float) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Per-frame poses, camera and HUD data, and the scene's settings."""
    from tetherkite.app import criteria
    from tetherkite.app.video_scene import chase_cameras

    truth = criteria.load_truth(run_dir / "truth.npz")
    t = np.asarray(truth["t"], dtype=float)
    n = frame_count(float(t[-1] - t[0]), fps)
    times = t[0] + np.arange(n) / fps
    idx = np.clip(np.searchsorted(t, times - 1e-9), 0, len(t) - 1)  # first sample at or after
    settings = _run_settings(run_dir, truth)
    ex_t, ex = _load_explain(run_dir / "explain.jsonl")
    tension = criteria.tension(truth)
    alpha = criteria.tether_angle(truth)
    points = np.asarray(truth["tether_points"], dtype=float)
    seg = np.asarray(truth.get("tether_segment_tension", np.zeros((len(t), 0))), dtype=float)
    lengths = np.linalg.norm(np.diff(points, axis=1), axis=2)
    cams = chase_cameras(truth["rover_pos"][idx], truth["drone_pos"][idx])
    frames = []
    for k, i in enumerate(idx):
        decision = None
        if len(ex_t):
            j = int(np.clip(np.searchsorted(ex_t, t[i] + 1e-9) - 1, 0, len(ex_t) - 1))
            decision = ex[j]
        frames.append(
            {
                "rover_pos": truth["rover_pos"][i].tolist(),
                "rover_quat": truth["rover_quat"][i].tolist(),
                "drone_pos": truth["drone_pos"][i].tolist(),
                "drone_quat": truth["drone_quat"][i].tolist(),
                "points": points[i].tolist(),
                "seg_tension": seg[i].tolist() if seg.ndim == 2 else [],
                "camera": cams[k],
                "hud": {
                    "t": float(t[i] - t[0]),
                    "tension": float(tension[i]),
                    "alpha": float(alpha[i]),
                    "wind": (float(truth["wind_force"][i, 0]), float(truth["wind_force"][i, 1])),
                    "activation": (decision or {}).get("activation"),
                    "sentence": (decision or {}).get("sentence", ""),
                },
            }
        )
    scene = {
        "segments": points.shape[1] - 1,
        # capsules as long as the longest stretch seen: overlapping, never gapped
        "segment_length": float(lengths.max()) if lengths.size else 0.1,
        "variant": settings["variant"],
        "t_eq": settings["t_eq"],
        "alpha_eq": settings["alpha_eq"],
        "band": settings["band"],
        "notes": settings["notes"],
    }
    return frames, scene


# ---------------------------------------------------------------------------------------------
# workers: one pybullet client each


_SCENE = None
_CONF: dict[str, Any] = {}


def _init_worker(scene_conf: dict[str, Any], width: int, height: int, quiet: bool = False) -> None:
    global _SCENE, _CONF
    from tetherkite.app.video_scene import Scene

    if quiet:
        # pybullet's C code prints its EGL banner on fd 1; keep the parent's terminal clean
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)

    _CONF = scene_conf
    _SCENE = Scene(
        scene_conf["segments"], scene_conf["segment_length"], width, height, scene_conf["variant"]
    )


def _render_chunk(chunk: list[dict[str, Any]]) -> tuple[list[bytes], str]:
    from tetherkite.app.video_hud import HudData, draw

    out = []
    for f in chunk:
        _SCENE.pose(
            f["rover_pos"],
            f["rover_quat"],
            f["drone_pos"],
            f["drone_quat"],
            f["points"],
            f["seg_tension"],
            _CONF["t_eq"],
        )
        rgb = _SCENE.render(f["camera"])
        bgr = np.ascontiguousarray(rgb[:, :, ::-1])
        hud = HudData(
            t_eq=_CONF["t_eq"], band=_CONF["band"], alpha_eq=_CONF["alpha_eq"], **f["hud"]
        )
        out.append(draw(bgr, hud).tobytes())
    return out, _SCENE.renderer_name


def _encode(path: str, fourcc: str, fps: float, size: tuple[int, int], frames) -> None:
    """Encoder process: write the raw BGR frames that arrive on ``frames`` until ``None``."""
    w = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*fourcc), fps, size)
    if not w.isOpened():
        raise SystemExit(f"{path}: cv2.VideoWriter could not open {fourcc}")
    width, height = size
    try:
        while (raw := frames.get()) is not None:
            w.write(np.frombuffer(raw, np.uint8).reshape(height, width, 3))
    finally:
        w.release()


class _ProcessWriter:
    """A cv2.VideoWriter in a process of its own, fed through a bounded queue.

    VP9 costs about 40 ms a 640x480 frame here, as much as rendering it: encoding the WebM beside
    the rendering instead of after it in the same process nearly halves the video's wall time."""

    def __init__(self, path: Path, fourcc: str, fps: float, size: tuple[int, int]):
        ctx = mp.get_context("spawn")
        self.path = path
        self.queue = ctx.Queue(maxsize=16)
        self.proc = ctx.Process(
            target=_encode, args=(str(path), fourcc, fps, size, self.queue), daemon=True
        )
        self.proc.start()

    def write(self, img: np.ndarray) -> None:
        self.queue.put(img.tobytes())

    def release(self) -> None:
        if self.proc.is_alive():
            self.queue.put(None)
        self.proc.join(timeout=600)
        if self.proc.exitcode != 0:
            raise RuntimeError(f"{self.path}: the encoder process failed ({self.proc.exitcode})")


def render_video(
    run_dir: str | Path,
    *,
    out_dir: str | Path | None = None,
    width: int = 640,
    height: int = 480,
    fps: float = 25.0,
    workers: int | None = None,
    progress: bool = True,
    write: bool = True,
) -> VideoResult:
    """Render ``run_dir`` to ``video.mp4`` and ``video.webm`` in ``out_dir`` (default run_dir).

    ``write=False`` renders without encoding (used by the benchmark to time rendering alone).
    """
    run_dir = Path(run_dir)
    out = Path(out_dir) if out_dir is not None else run_dir
    if width < 64 or height < 48 or width % 2 or height % 2:
        raise ValueError(f"size: expected even width >= 64 and height >= 48, got {width}x{height}")
    if not fps > 0:
        raise ValueError(f"fps: expected > 0, got {fps}")
    # default: one core for the WebM encoder, the others render (measured on 2 cores: 8.9 frames/s
    # with one renderer, 7.6 with two fighting the encoder for the cores)
    workers = max(1, int(workers or (os.cpu_count() or 2) - 1))
    frames, scene = build_frames(run_dir, fps)
    notes = list(scene["notes"])
    codec = "VP90" if vp9_available() else "VP80"
    if codec == "VP80":
        notes.append("this opencv build cannot write VP9: video.webm is VP8")
    writers, files = [], []
    if write:
        out.mkdir(parents=True, exist_ok=True)
        path = out / "video.mp4"
        w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
        if not w.isOpened():
            raise RuntimeError(f"{path}: cv2.VideoWriter could not open mp4v")
        writers.append(w)
        files.append(path)
        writers.append(_ProcessWriter(out / "video.webm", codec, fps, (width, height)))
        files.append(out / "video.webm")
    chunks = [frames[i : i + CHUNK] for i in range(0, len(frames), CHUNK)]
    started = time.perf_counter()
    renderer = "?"
    pool = None
    bar = _progress(progress, len(frames))
    try:
        if workers == 1:
            _init_worker(scene, width, height)
            results = map(_render_chunk, chunks)
            pool = None
        else:
            # spawn: a fresh interpreter per worker, no pybullet state inherited; an executor
            # (not mp.Pool) so a worker that dies raises BrokenProcessPool instead of hanging
            pool = ProcessPoolExecutor(
                workers, mp_context=mp.get_context("spawn"), initializer=_init_worker,
                initargs=(scene, width, height, True),
            )  # fmt: skip
            results = pool.map(_render_chunk, chunks)
        for images, used in results:
            renderer = used
            for raw in images:
                img = np.frombuffer(raw, np.uint8).reshape(height, width, 3)
                for w in writers:
                    w.write(img)
            if bar is not None:
                bar[0].advance(bar[1], len(images))
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        if workers == 1 and _SCENE is not None:
            _SCENE.close()
        if bar is not None:
            bar[0].stop()
        for w in writers:
            w.release()
    seconds = time.perf_counter() - started
    if renderer == "tiny":
        notes.append("eglRenderer did not load: frames drawn with ER_TINY_RENDERER")
    return VideoResult(
        files, len(frames), fps, (width, height), workers, renderer, codec, seconds, notes
    )


def _progress(enabled: bool, total: int):
    if not enabled:
        return None
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    bar = Progress(
        TextColumn("rendering"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        transient=False,
    )
    task = bar.add_task("frames", total=total)
    bar.start()
    return bar, task


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tetherkite video", description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, help="a run folder holding truth.npz")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--fps", type=float, default=25.0)
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help="default: cores - 1 (the WebM encoder has its own)",
    )
    parser.add_argument("--out", type=Path, default=None, help="folder for the videos")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    if not (args.run_dir / "truth.npz").is_file():
        print(
            f"{args.run_dir}: truth.npz: expected a run folder holding it, got none",
            file=sys.stderr,
        )
        return 2
    try:
        result = render_video(
            args.run_dir,
            out_dir=args.out,
            width=args.width,
            height=args.height,
            fps=args.fps,
            workers=args.workers,
            progress=not args.no_progress,
        )
    except ValueError as err:
        print(f"tetherkite video: {err}", file=sys.stderr)
        return 2
    for note in result.notes:
        print(f"note: {note}")
    print(
        f"{result.frames} frames {result.size[0]}x{result.size[1]} at {result.fps:g} fps, "
        f"{result.render_fps:.1f} frames/s with {result.workers} workers ({result.renderer}): "
        + ", ".join(str(f) for f in result.files)
    )
    return 0
