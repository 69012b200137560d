"""The mission video: rendered headless from a recorded run, decodable, of the expected size and
frame count, in MP4 and WebM."""

from __future__ import annotations

import cv2
import numpy as np
from test_plots_criteria import synthetic_run

from tetherkite.app import video
from tetherkite.app.video_scene import tension_colour


def _decode(path):
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append(img)
    cap.release()
    return frames


def test_video_files_decode_with_the_expected_frames_and_size(tmp_path):
    synthetic_run(tmp_path, "smoke", duration=1.0)
    result = video.render_video(tmp_path, width=160, height=120, fps=8, workers=2, progress=False)
    expected = video.frame_count(1.0, 8)
    assert expected == 9  # t = 0, 1/8, ..., 1
    assert result.frames == expected
    assert {p.name for p in result.files} == {"video.mp4", "video.webm"}
    for path in result.files:
        frames = _decode(path)
        assert len(frames) == expected, path.name
        assert frames[0].shape == (120, 160, 3), path.name
        # not a blank picture: sky, ground and HUD differ
        assert float(np.std(frames[-1])) > 10.0
    assert result.renderer in ("egl", "tiny")
    assert result.webm_codec == ("VP90" if video.vp9_available() else "VP80")


def test_cli_rejects_a_folder_without_truth(tmp_path):
    assert video.main([str(tmp_path), "--no-progress"]) == 2
    assert list(tmp_path.iterdir()) == []


def test_tension_colours_grade_from_slack_to_twice_nominal():
    assert tension_colour(0.0, 4.0) == (0.55, 0.55, 0.55, 1.0)  # slack: grey
    green = tension_colour(4.0, 4.0)
    red = tension_colour(8.0, 4.0)
    assert green[1] == 1.0 and green[0] == 0.0
    assert red[0] == 1.0 and red[1] == 0.0
