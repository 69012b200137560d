"""The mission video: H.264 in an MP4 a browser can stream (yuv420p, ``moov`` before ``mdat``)
read back with PyAV, of the expected size, frame count and duration, with a poster frame; WebM
only on request; a camera that keeps both vehicles and the tether in frame with the vehicles
large enough to see; native banners kept out of the terminal; a folder without the run's truth
refused."""

from __future__ import annotations

import math
import struct
import subprocess
import sys

import av
import cv2
import numpy as np
import pytest

from tests.app.test_plots_criteria import synthetic_run
from tetherkite.app.run import criteria
from tetherkite.app.video import command as video
from tetherkite.app.video.scene import (
    DRONE_SPAN,
    FOV_DEG,
    LADDER,
    ROVER_SPAN,
    chase_camera,
    perspective,
    project,
    tension_colour,
)


def top_level_boxes(path) -> list[str]:
    """The types of an MP4's top-level boxes, in file order (ISO/IEC 14496-12 box headers)."""
    data = path.read_bytes()
    types, pos = [], 0
    while pos + 8 <= len(data):
        size, kind = struct.unpack(">I4s", data[pos : pos + 8])
        if size == 1:  # 64-bit largesize follows the type
            size = struct.unpack(">Q", data[pos + 8 : pos + 16])[0]
        elif size == 0:  # to the end of the file
            size = len(data) - pos
        assert size >= 8, f"{path.name}: corrupt box at {pos}"
        types.append(kind.decode("latin-1"))
        pos += size
    assert pos == len(data), f"{path.name}: boxes do not tile the file"
    return types


def _read(path):
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        info = {
            "codec": s.codec_context.name,
            "pix_fmt": s.codec_context.pix_fmt,
            "size": (s.codec_context.width, s.codec_context.height),
            "duration": float(s.duration * s.time_base) if s.duration else None,
            "rate": float(s.average_rate),
        }
        frames = [f.to_ndarray(format="bgr24") for f in c.decode(s)]
    return info, frames


@pytest.mark.slow
def test_mp4_is_h264_yuv420p_faststart_with_every_frame(tmp_path):
    # a folder without truth.npz: refused, nothing written (the render below writes there)
    assert video.main([str(tmp_path), "--no-progress"]) == 2
    assert list(tmp_path.iterdir()) == []
    synthetic_run(tmp_path, "smoke", duration=1.0)
    result = video.render_video(tmp_path, width=160, height=120, fps=8, workers=2, progress=False)
    expected = video.frame_count(1.0, 8)
    assert expected == 9  # t = 0, 1/8, ..., 1
    assert result.frames == expected
    assert set(result.files) == {tmp_path / "video.mp4", tmp_path / "poster.png"}
    assert not (tmp_path / "video.webm").exists()  # WebM only on request
    info, frames = _read(tmp_path / "video.mp4")
    assert info["codec"] == "h264"
    assert info["pix_fmt"] == "yuv420p"
    assert info["size"] == (160, 120)
    assert len(frames) == expected
    assert math.isclose(info["rate"], 8.0)
    assert math.isclose(info["duration"], expected / 8, abs_tol=1 / 8 + 1e-6)
    # not a blank picture: sky, ground, bodies and HUD differ
    assert float(np.std(frames[-1])) > 10.0
    boxes = top_level_boxes(tmp_path / "video.mp4")
    assert "moov" in boxes and "mdat" in boxes
    assert boxes.index("moov") < boxes.index("mdat"), boxes  # +faststart
    poster = cv2.imread(str(tmp_path / "poster.png"))
    assert poster.shape == (120, 160, 3)
    assert result.renderer in ("egl", "tiny")


@pytest.mark.slow
def test_webm_on_request_is_vp9_with_every_frame(tmp_path):
    synthetic_run(tmp_path, "smoke", duration=0.5)
    out = tmp_path / "out"
    assert video.main([str(tmp_path), "--no-progress", "--webm", "--fps", "8", "--out", str(out),
                       "--video-size", "160x120"]) == 0  # fmt: skip
    info, frames = _read(out / "video.webm")
    assert info["codec"] == "vp9" and info["size"] == (160, 120)
    assert len(frames) == video.frame_count(0.5, 8)
    assert _read(out / "video.mp4")[0]["codec"] == "h264"


@pytest.mark.slow
def test_terminal_shows_no_native_banners_they_go_to_render_log(tmp_path):
    synthetic_run(tmp_path, "smoke", duration=0.3)
    proc = subprocess.run(
        [sys.executable, "-m", "tetherkite", "video", str(tmp_path), "--no-progress",
         "--video-size", "160x120", "--fps", "10"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    said = proc.stdout + proc.stderr
    for banner in ("EGL", "GL_VENDOR", "ven = ", "pybullet build time", "Destroy"):
        assert banner not in said, said
    # positive control: the banners were printed, into the run folder's log
    log = (tmp_path / "render.log").read_text(errors="replace")
    assert "pybullet build time" in log


def test_camera_frames_drone_rover_and_tether_with_vehicles_large_enough(tmp_path):
    synthetic_run(tmp_path, "paper-fuzzy", duration=20.0)
    truth = criteria.load_truth(tmp_path / "truth.npz")
    t = truth["t"]
    idx = np.searchsorted(t, np.arange(t[0], t[-1], 1 / 25.0))  # the frames of a 25 fps video
    rover, drone, tether = (
        truth["rover_pos"][idx],
        truth["drone_pos"][idx],
        truth["tether_points"][idx],
    )
    # the rover drives 7 m away: a camera that stood still would lose it
    assert np.linalg.norm(rover[-1] - rover[0]) > 5.0
    w, h = 640, 480
    shot = chase_camera(rover, drone, tether, w, h)
    proj = perspective(w, h)
    tan_half = math.tan(math.radians(FOV_DEG) / 2)
    for k in range(len(rover)):
        pts = np.vstack([rover[k], drone[k], tether[k]])
        px, front = project(pts, shot.views[k], proj, w, h)
        assert front.all(), k
        assert (px[:, 0] >= 0).all() and (px[:, 0] < w).all(), (k, px)
        assert (px[:, 1] >= 0).all() and (px[:, 1] < h).all(), (k, px)
        fwd = -shot.views[k][2, :3]
        for pos, span, level in (
            (drone[k], DRONE_SPAN, shot.drone_level[k]),
            (rover[k], ROVER_SPAN, shot.rover_level[k]),
        ):
            depth = float(np.dot(pos - shot.eyes[k], fwd))
            size_px = span * LADDER**level * h / (2 * depth * tan_half)
            assert size_px >= 24.0, (k, size_px)
    # smooth: the eye never jumps more than 1/10 of the view distance between frames
    step = np.linalg.norm(np.diff(shot.eyes, axis=0), axis=1)
    dist = np.linalg.norm(shot.eyes - drone, axis=1)
    assert (step < 0.1 * dist[1:]).all()


def test_tension_colours_grade_from_slack_to_twice_nominal():
    assert tension_colour(0.0, 4.0) == (0.55, 0.55, 0.55, 1.0)  # slack: grey
    green = tension_colour(4.0, 4.0)
    red = tension_colour(8.0, 4.0)
    assert green[1] == 1.0 and green[0] == 0.0
    assert red[0] == 1.0 and red[1] == 0.0


def test_winch_line_is_covered_by_capsules_that_end_at_the_first_joint():
    """With a winch the first span (anchor to the first joint) is metres long: its capsules
    share it evenly and the chain's capsules keep their own length, so nothing is drawn past the
    drone (a 5 m capsule per link once overshot it by metres)."""
    import pybullet as p

    from tetherkite.app.video.scene import Scene

    scene = Scene(3, 0.4, 160, 120, None, anchor_capsules=4)
    try:
        pts = np.array([[0, 0, 0], [0, 0, 1.6], [0, 0, 2.0], [0, 0, 2.4]], dtype=float)
        scene.pose([5, 5, 0], [0, 0, 0, 1], [0, 0, 2.4], [0, 0, 0, 1], pts, [4, 4, 4], 4.0)
        z = [
            p.getBasePositionAndOrientation(b, physicsClientId=scene.client)[0][2]
            for b in scene.segments
        ]
        assert len(z) == 3 + 4 - 1
        assert np.allclose(z, [0.2, 0.6, 1.0, 1.4, 1.8, 2.2], atol=1e-9)
        assert max(z) + 0.2 <= 2.4 + 1e-9  # the last capsule ends at the drone
    finally:
        p.disconnect(physicsClientId=scene.client)


def test_hud_says_when_the_tether_parted_and_the_length_out():
    from tetherkite.app.video.hud import HudData, draw

    base = dict(t=22.4, tension=0.02, t_eq=4.0, band=None, alpha=1.4, alpha_eq=1.22,
                wind=(0.0, 0.0), activation=None, sentence="")  # fmt: skip
    plain = draw(np.full((480, 640, 3), 120, np.uint8), HudData(**base))
    parted = draw(
        np.full((480, 640, 3), 120, np.uint8), HudData(**base, length=5.0, parted_at=20.84)
    )
    band = (slice(104, 150), slice(0, 300))  # under the top-left panel
    red = (parted[band][..., 2] > 200) & (parted[band][..., 1] < 120)
    assert red.sum() > 200, "no red banner under the panel"
    assert not ((plain[band][..., 2] > 200) & (plain[band][..., 1] < 120)).any()
    assert (parted[:104, 230:300] != plain[:104, 230:300]).any(), "no length on the panel"


# ---------------------------------------------------------------------------------------------
# a render or an encoder that fails: its error, at once, and no half-written video


@pytest.mark.timeout(20)
def test_an_encoder_that_refuses_its_settings_raises_at_close_instead_of_hanging(tmp_path):
    # libx264 cannot open an odd-sized yuv420p stream: the codec opens at the flush, in the
    # encoder's thread, which then ended while close() joined it
    writer = video.AvWriter(tmp_path / "v.mp4", "libx264", 25.0, (101, 101), video.H264_OPTIONS)
    with pytest.raises(video.EncodeError, match="encoding failed"):
        writer.close()
    assert not writer.thread.is_alive()


@pytest.mark.timeout(20)
def test_an_encoder_that_dies_mid_stream_fails_the_writes_and_close_promptly(tmp_path, monkeypatch):
    import av

    class Broken:
        @staticmethod
        def from_ndarray(*_a, **_k):
            raise MemoryError("no room for the frame")

    monkeypatch.setattr(av, "VideoFrame", Broken)
    w, h = 64, 48
    writer = video.AvWriter(tmp_path / "v.mp4", "libx264", 25.0, (w, h), video.H264_OPTIONS)
    raw = bytes(w * h * 3 // 2)
    with pytest.raises(video.EncodeError, match="no room for the frame"):
        for _ in range(10 * writer.queue.maxsize):  # more than the queue holds
            writer.write(raw)
    with pytest.raises(video.EncodeError, match="no room for the frame"):
        writer.close()


@pytest.mark.timeout(60)
def test_a_render_worker_that_dies_ends_render_video_with_its_error_and_no_video(
    tmp_path, monkeypatch
):
    synthetic_run(tmp_path, "smoke", duration=0.5)
    before = sorted(p.name for p in tmp_path.iterdir())

    class DeadPool:
        """A pool whose worker died of the frame it was asked to draw."""

        def __init__(self, *_a, **_k):
            pass

        def map(self, fn, chunks):
            raise MemoryError("Unable to allocate 28.0 GiB for an array")

        def shutdown(self, **_k):
            pass

    monkeypatch.setattr(video, "ProcessPoolExecutor", DeadPool)
    with pytest.raises(MemoryError, match="28.0 GiB"):
        video.render_video(tmp_path, width=160, height=120, fps=8, workers=1, progress=False)
    after = sorted(p.name for p in tmp_path.iterdir())
    assert "video.mp4" not in after and "poster.png" not in after
    assert set(before) <= set(after)  # the run's own files untouched
    # and the command says so in one line, exit code 1
    assert video.main([str(tmp_path), "--no-progress", "--video-size", "160x120"]) == 1


@pytest.mark.timeout(120)
@pytest.mark.slow
def test_an_encoder_that_fails_in_a_real_render_ends_it_with_its_error_and_no_video(
    tmp_path, monkeypatch
):
    import av

    class Broken:
        @staticmethod
        def from_ndarray(*_a, **_k):
            raise RuntimeError("the encoder broke")

    synthetic_run(tmp_path, "smoke", duration=1.0)
    monkeypatch.setattr(av, "VideoFrame", Broken)  # the encoder's thread is in this process
    with pytest.raises(video.EncodeError, match="the encoder broke"):
        video.render_video(tmp_path, width=160, height=120, fps=25, workers=1, progress=False)
    assert not (tmp_path / "video.mp4").exists() and not (tmp_path / "poster.png").exists()
    assert (tmp_path / "truth.npz").is_file()
