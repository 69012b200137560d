"""`tetherkite video RUN_DIR`: render a recorded run headless to ``video.mp4`` (H.264) and
``poster.png``, and to ``video.webm`` (VP9) on request.

The frames are rebuilt from ``truth.npz`` (the simulator's state at every control tick) and
``explain.jsonl`` (the fuzzy decisions, for the HUD), not from a live simulation, so a run can be
rendered again at another size or frame rate. Frames are rendered in worker processes, each with
its own pybullet client (``tetherkite.app.video.scene``), over ordered chunks of frames; a worker
draws the HUD and converts its frame to I420 (yuv420p, half the bytes of BGR to ship), and the
parent only feeds the encoder. The MP4 is written by PyAV's libx264 (no system ffmpeg) with
``+faststart`` so the index (``moov``) precedes the data and a browser can play it from the first
bytes; the encoder runs in a thread of its own, as PyAV releases the GIL while encoding.

The native libraries' chatter (EGL/GL banners of pybullet's plugin, Mesa) goes to
``render.log`` in the output folder, not to the user's terminal.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import multiprocessing as mp
import os
import queue
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from tetherkite.common import cli_options

#: WIDTHxHEIGHT bounds: the smallest frame the HUD still fits in, the largest 4K UHD (a 28 GiB
#: frame would end the worker in a MemoryError); yuv420p halves both, so both must be even
SMALLEST, LARGEST = (64, 48), (3840, 2160)
#: frames per second
FPS = (1.0, 120.0)
#: s, the longest the parent waits for room in an encoder's queue before it looks whether the
#: encoder is still there
_QUEUE_POLL_S = 0.5

CHUNK = 8  # frames per task: small enough to keep both cores busy to the end
TRAIL_S = 4.0  # s of the drone's path drawn behind it, fading
PATH_POINTS = 240  # the rover's whole path, decimated to at most this many points
WIND_ARROW_M_PER_N = 0.25  # the wind arrow in the scene: 0.25 m per newton on the drone
H264_OPTIONS = {"preset": "veryfast", "crf": "23"}
VP9_OPTIONS = {"deadline": "realtime", "cpu-used": "8", "row-mt": "1", "b": "0", "crf": "34"}


@dataclass
class VideoResult:
    """What was written, and how fast."""

    files: list[Path]
    frames: int
    fps: float
    size: tuple[int, int]
    workers: int
    renderer: str
    codec: str
    seconds: float
    notes: list[str] = field(default_factory=list)

    @property
    def render_fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else math.inf


def frame_count(duration: float, fps: float) -> int:
    """Frames for a recording of ``duration`` seconds: one at t = 0 and one every 1/fps after."""
    return int(math.floor(duration * fps + 1e-9)) + 1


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
    """T_eq, alpha_eq, the tension band and the rover's goal from the run's scenario.toml."""
    from tetherkite.app.run.criteria import tension

    fallback = {
        "t_eq": float(np.median(tension(truth))) or 1.0,
        "alpha_eq": math.radians(70.0),
        "band": None,
        "goal": None,
        "notes": [],
    }
    file = run_dir / "scenario.toml"
    if not file.is_file():
        fallback["notes"].append("no scenario.toml: T_eq taken as the median tension")
        return fallback
    from tetherkite.app.scenario import load_scenario

    s = load_scenario(file)
    ctrl = s.mission.controller
    path = s.mission.path
    return {
        "t_eq": float(ctrl.T_eq),
        "alpha_eq": float(ctrl.alpha_eq),
        "band": s.expect.tension_band,
        "goal": tuple(map(float, path.goal)) if path.kind in ("goal", "line") else None,
        "notes": [],
    }


def _pixels(px: np.ndarray, front: np.ndarray) -> list[list[int]] | None:
    """Pixel polyline for cv2, or None when a point is behind the camera."""
    if not front.all():
        return None
    return np.round(px).astype(int).tolist()


def build_frames(
    run_dir: Path, fps: float, width: int = 640, height: int = 480
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Per-frame poses, camera, overlays and HUD data, and the scene's settings."""
    from tetherkite.app.run import criteria

    with quiet_native(None):  # importing pybullet prints its build-time banner from C
        from tetherkite.app.video.scene import chase_camera, perspective, project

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
    links = lengths[:, 1:] if lengths.shape[1] > 1 else lengths
    seg_len = float(links.max()) if links.size and links.max() > 0 else 0.1
    first_span = float(lengths[:, 0].max()) if lengths.size else 0.0
    rover, drone = np.asarray(truth["rover_pos"], float), np.asarray(truth["drone_pos"], float)
    wind = np.asarray(truth["wind_force"], dtype=float)
    winch_len = truth.get("winch_length")
    shot = chase_camera(rover[idx], drone[idx], points[idx], width, height)
    proj = perspective(width, height)
    step = max(1, len(t) // PATH_POINTS)
    path = np.c_[rover[::step, :2], np.full(len(rover[::step]), 0.004)]
    frames = []
    for k, i in enumerate(idx):
        decision = None
        if len(ex_t):
            j = int(np.clip(np.searchsorted(ex_t, t[i] + 1e-9) - 1, 0, len(ex_t) - 1))
            decision = ex[j]
        view = shot.views[k]
        trail = drone[idx[max(0, k - int(TRAIL_S * fps)) : k + 1]]
        tpx, tfront = project(trail, view, proj, width, height)
        ppx, pfront = project(path, view, proj, width, height)
        arrow = np.stack([drone[i], drone[i] + WIND_ARROW_M_PER_N * wind[i]])
        apx, afront = project(arrow, view, proj, width, height)
        frames.append(
            {
                "rover_pos": rover[i].tolist(),
                "rover_quat": truth["rover_quat"][i].tolist(),
                "drone_pos": drone[i].tolist(),
                "drone_quat": truth["drone_quat"][i].tolist(),
                "points": points[i].tolist(),
                "seg_tension": seg[i].tolist() if seg.ndim == 2 else [],
                "view": view,
                "levels": (int(shot.drone_level[k]), int(shot.rover_level[k])),
                "overlay": {
                    "trail": np.round(tpx[tfront]).astype(int).tolist(),
                    "path": _pixels(ppx, pfront),
                    "wind": _pixels(apx, afront) if np.linalg.norm(wind[i]) > 0.05 else None,
                },
                "hud": {
                    "t": float(t[i] - t[0]),
                    "tension": float(tension[i]),
                    "alpha": float(alpha[i]),
                    "wind": (float(wind[i, 0]), float(wind[i, 1])),
                    "activation": (decision or {}).get("activation"),
                    "sentence": (decision or {}).get("sentence", ""),
                    "length": None if winch_len is None else float(winch_len[i]),
                    "parted_at": _parted_at(truth, i),
                },
            }
        )
    scene = {
        "segments": points.shape[1] - 1,
        # capsules as long as the longest link seen: overlapping, never gapped; the first span
        # (anchor to chain, the winch's paid-out line) gets as many of them as it needs
        "segment_length": seg_len,
        "anchor_capsules": max(1, math.ceil(first_span / seg_len)),
        "goal": settings["goal"],
        "t_eq": settings["t_eq"],
        "alpha_eq": settings["alpha_eq"],
        "band": settings["band"],
        "notes": settings["notes"],
    }
    return frames, scene


def _parted_at(truth, i: int) -> float | None:
    """Sim time at which the tether parted, from tick ``i`` on (truth ``winch_broken``)."""
    if "winch_broken" not in truth or not bool(truth["winch_broken"][i]):
        return None
    return float(truth["winch_break_t"][i] - truth["t"][0])


# ---------------------------------------------------------------------------------------------
# workers: one pybullet client each


_SCENE = None
_CONF: dict[str, Any] = {}


@contextlib.contextmanager
def quiet_native(log: Path | None):
    """Point the C-level stdout and stderr (fds 1 and 2) at ``log`` (or /dev/null) meanwhile:
    pybullet's EGL plugin and Mesa print their banners there, under Python's nose."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    target = os.open(str(log) if log else os.devnull, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
    try:
        os.dup2(target, 1)
        os.dup2(target, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, target):
            os.close(fd)


def _init_worker(scene_conf: dict[str, Any], width: int, height: int, log: str | None) -> None:
    """Build this worker process's scene. Its C-level stdout and stderr go to ``log`` for good
    (pybullet prints at import, the EGL plugin when it loads, Mesa at the first frames), so the
    parent's terminal keeps only the progress bar; Python errors still reach the parent, pickled
    by the executor."""
    global _SCENE, _CONF
    fd = os.open(log or os.devnull, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    from tetherkite.app.video.scene import Scene

    _CONF = scene_conf
    _SCENE = Scene(
        scene_conf["segments"], scene_conf["segment_length"], width, height, scene_conf["goal"],
        anchor_capsules=scene_conf.get("anchor_capsules", 1),
    )  # fmt: skip


def _render_chunk(chunk: list[dict[str, Any]]) -> tuple[list[bytes], str]:
    """Render, overlay, HUD and convert to I420: the bytes of each frame, ready to encode."""
    import cv2

    from tetherkite.app.video.hud import HudData, draw, draw_overlay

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
            f["levels"],
        )
        bgr = _SCENE.frame(f["view"])
        draw_overlay(bgr, **f["overlay"])
        hud = HudData(
            t_eq=_CONF["t_eq"], band=_CONF["band"], alpha_eq=_CONF["alpha_eq"], **f["hud"]
        )
        draw(bgr, hud)
        out.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2YUV_I420).tobytes())
    return out, _SCENE.renderer_name


class EncodeError(RuntimeError):
    """An encoder that failed: the message names the file and the cause."""


class AvWriter:
    """One PyAV output file fed from a bounded queue by a thread of its own: the encoder
    (libx264, libvpx-vp9) releases the GIL, so encoding overlaps the parent's other work.

    The thread ends at the end-of-frames marker (``None``) or at its first error, which
    ``write`` and ``close`` then raise as :class:`EncodeError`; neither side ever waits on the
    other once it is gone (the parent's puts look every ``_QUEUE_POLL_S`` whether the thread is
    alive; the thread does not drain a queue nobody may fill again).
    """

    def __init__(
        self,
        path: Path,
        codec: str,
        fps: float,
        size: tuple[int, int],
        options: dict[str, str],
        container_options: dict[str, str] | None = None,
    ):
        import av

        self.path, self.size = path, size
        self.container = av.open(str(path), "w", options=container_options or {})
        self.stream = self.container.add_stream(codec, rate=Fraction(fps).limit_denominator(1001))
        self.stream.width, self.stream.height = size
        self.stream.pix_fmt = "yuv420p"
        self.stream.options = dict(options)
        self.queue: queue.Queue = queue.Queue(maxsize=32)
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, name=f"encode {path.name}", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        import av

        w, h = self.size
        k = 0
        try:
            while (raw := self.queue.get()) is not None:
                yuv = np.frombuffer(raw, np.uint8).reshape(h * 3 // 2, w)
                frame = av.VideoFrame.from_ndarray(yuv, format="yuv420p")
                frame.pts = k
                k += 1
                self.container.mux(self.stream.encode(frame))
            self.container.mux(self.stream.encode(None))  # flush the encoder
        except BaseException as err:  # raised by write() or close() in the parent's thread
            self.error = err

    def _raise_error(self) -> None:
        if self.error is not None:
            raise EncodeError(f"{self.path}: encoding failed: {self.error}") from self.error

    def _put(self, item: bytes | None) -> None:
        while self.thread.is_alive():
            try:
                self.queue.put(item, timeout=_QUEUE_POLL_S)
                return
            except queue.Full:
                continue
        self._raise_error()
        raise EncodeError(f"{self.path}: the encoder thread ended before the last frame")

    def write(self, raw: bytes) -> None:
        self._raise_error()
        self._put(raw)

    def close(self) -> None:
        """Flush and close the file; raise the encoder's error if it had one."""
        try:
            if self.error is None and self.thread.is_alive():
                self._put(None)
            self.thread.join()
        finally:
            try:
                self.container.close()
            except Exception:
                if self.error is None:
                    raise
        self._raise_error()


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
    webm: bool = False,
) -> VideoResult:
    """Render ``run_dir`` to ``video.mp4`` (and ``video.webm`` if ``webm``) and ``poster.png`` in
    ``out_dir`` (default run_dir).

    ``write=False`` renders without encoding (used by the benchmark to time rendering alone).
    """
    import cv2

    run_dir = Path(run_dir)
    out = Path(out_dir) if out_dir is not None else run_dir
    try:
        parse_size(f"{width}x{height}")
    except argparse.ArgumentTypeError as err:
        raise ValueError(f"size: {err}") from None
    if not FPS[0] <= fps <= FPS[1]:
        raise ValueError(f"fps: expected a number in [{FPS[0]:g}, {FPS[1]:g}], got {fps!r}")
    # default: every core renders; encoding H.264 is about 6 ms a frame, in the parent's thread
    workers = max(1, int(workers or os.cpu_count() or 2))
    frames, scene = build_frames(run_dir, fps, width, height)
    notes = list(scene["notes"])
    out.mkdir(parents=True, exist_ok=True)
    log = out / "render.log"
    writers, files = [], []
    if write:
        writers.append(
            AvWriter(
                out / "video.mp4", "libx264", fps, (width, height), H264_OPTIONS,
                {"movflags": "+faststart"},
            )
        )  # fmt: skip
        if webm:
            writers.append(
                AvWriter(out / "video.webm", "libvpx-vp9", fps, (width, height), VP9_OPTIONS)
            )
        files = [w.path for w in writers] + [out / "poster.png"]
    poster_at = len(frames) // 2  # the middle of the mission: both vehicles under way
    poster = None
    chunks = [frames[i : i + CHUNK] for i in range(0, len(frames), CHUNK)]
    started = time.perf_counter()
    renderer = "?"
    pool = None
    bar = _progress(progress, len(frames))
    done = 0
    rendered = False
    try:
        # workers, even just one: the parent never loads GL, so its terminal stays clean. spawn:
        # a fresh interpreter per worker, no pybullet state inherited; an executor (not mp.Pool)
        # so a worker that dies raises BrokenProcessPool instead of hanging
        pool = ProcessPoolExecutor(
            workers, mp_context=mp.get_context("spawn"), initializer=_init_worker,
            initargs=(scene, width, height, str(log)),
        )  # fmt: skip
        results = pool.map(_render_chunk, chunks)
        for images, used in results:
            renderer = used
            for raw in images:
                if done == poster_at:
                    poster = raw
                for w in writers:
                    w.write(raw)
                done += 1
            if bar is not None:
                bar[0].advance(bar[1], len(images))
        rendered = True
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        if bar is not None:
            bar[0].stop()
        errors = _close_all(writers)
        if errors or not rendered:  # no half-written video beside the run's files
            for w in writers:
                w.path.unlink(missing_ok=True)
    if errors:
        raise errors[0]
    if write and poster is not None:
        yuv = np.frombuffer(poster, np.uint8).reshape(height * 3 // 2, width)
        cv2.imwrite(str(out / "poster.png"), cv2.cvtColor(yuv, cv2.COLOR_YUV2BGR_I420))
    seconds = time.perf_counter() - started
    if renderer == "tiny":
        notes.append("eglRenderer did not load: frames drawn with ER_TINY_RENDERER")
    return VideoResult(
        files, len(frames), fps, (width, height), workers, renderer, "h264", seconds, notes
    )


def _close_all(writers: list[AvWriter]) -> list[Exception]:
    """Close every writer, even after one failed; their errors, in order."""
    errors = []
    for w in writers:
        try:
            w.close()
        except Exception as err:  # each writer's own; the first is raised once all are closed
            errors.append(err)
    return errors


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


#: ``"640x480"`` -> (640, 480), within SMALLEST .. LARGEST
parse_size = cli_options.size(SMALLEST, LARGEST)


def add_video_options(ap, *, fps_flag: str) -> None:
    """``--video-size``, ``fps_flag`` and ``--workers``, checked as the renderer needs them."""
    ap.add_argument(
        "--video-size", type=parse_size, default=(640, 480), metavar="WxH",
        help=f"WIDTHxHEIGHT, even, {SMALLEST[0]}x{SMALLEST[1]} to {LARGEST[0]}x{LARGEST[1]} "
        "(default 640x480)",
    )  # fmt: skip
    ap.add_argument(
        fps_flag, type=cli_options.number(*FPS), default=25.0, metavar="FPS",
        help=f"frames per second, {FPS[0]:g} to {FPS[1]:g} (default 25)",
    )  # fmt: skip
    ap.add_argument(
        "--workers", type=cli_options.workers, default=None, metavar="N",
        help=f"render processes, {cli_options.WORKERS[0]} to {cli_options.WORKERS[1]} "
        "(default: one per core)",
    )  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Exit code 0 when the files are written, 1 when rendering or encoding failed (no partial
    video is left), 2 when an option or the run folder is bad (nothing is rendered)."""
    parser = cli_options.parser(
        "tetherkite video",
        "Render a recorded run folder headless to video.mp4 (H.264) and poster.png, and to "
        "video.webm (VP9) on request.",
        epilog="exit codes: 0 written; 1 rendering or encoding failed (no partial video left); "
        "2 a bad option or no run folder (nothing rendered)",
    )
    parser.add_argument("run_dir", type=cli_options.path, help="a run folder holding truth.npz")
    add_video_options(parser, fps_flag="--fps")
    parser.add_argument("--webm", action="store_true", help="also write video.webm (VP9)")
    parser.add_argument("--out", type=cli_options.path, default=None, help="folder for the videos")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    if not (args.run_dir / "truth.npz").is_file():
        print(
            f"tetherkite video: {args.run_dir}: truth.npz: expected a run folder holding it, "
            "got none",
            file=sys.stderr,
        )
        return 2
    width, height = args.video_size
    try:
        result = render_video(
            args.run_dir,
            out_dir=args.out,
            width=width,
            height=height,
            webm=args.webm,
            fps=args.fps,
            workers=args.workers,
            progress=not args.no_progress,
        )
    except Exception as err:  # a worker or the encoder failed: its error, in one line
        print(f"tetherkite video: rendering failed: {one_line(err)}", file=sys.stderr)
        return 1
    for note in result.notes:
        print(f"note: {note}")
    print(
        f"{result.frames} frames {result.size[0]}x{result.size[1]} at {result.fps:g} fps, "
        f"{result.render_fps:.1f} frames/s with {result.workers} workers ({result.renderer}): "
        + ", ".join(str(f) for f in result.files)
    )
    return 0


def one_line(err: BaseException) -> str:
    """``Type: message`` on one line (a worker's error may carry a remote traceback)."""
    text = " ".join(str(err).split()) or "no message"
    return f"{type(err).__name__}: {text}"
