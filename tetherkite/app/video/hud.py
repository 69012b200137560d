"""The mission video's head-up display, drawn with OpenCV onto each rendered frame.

Shows the sim time, a tension gauge (T against the pass band and T_eq), the tether angle alpha,
a top-down wind arrow (the true wind force on the drone, X_W right, Y_W up), and, for the fuzzy
controller, the pitch axis's 5x5 rule-activation grid (rows = input 2 NL..PL, columns = input 1
NL..PL, as the paper's Table 1) with the explanation sentence of that tick.
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass

import cv2
import numpy as np

TERMS = ("NL", "NM", "Z", "PM", "PL")
FONT = cv2.FONT_HERSHEY_SIMPLEX
WHITE = (255, 255, 255)


@dataclass(frozen=True)
class HudData:
    """What the HUD shows at one frame (all SI, angles in radians)."""

    t: float
    tension: float
    t_eq: float
    band: tuple[float, float] | None
    alpha: float
    alpha_eq: float
    wind: tuple[float, float]  # N, X_W and Y_W
    activation: list[list[float]] | None  # 5x5 or None
    sentence: str
    length: float | None = None  # m of line out, with a winch
    parted_at: float | None = None  # s, once the tether has parted


def _panel(img: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> None:
    """A translucent dark box so text stays legible on sky and ground alike."""
    x0, y0 = max(0, x0), max(0, y0)
    x1, y1 = min(img.shape[1], x1), min(img.shape[0], y1)
    roi = img[y0:y1, x0:x1]
    roi[:] = (roi.astype(np.uint16) * 2 // 5).astype(np.uint8)


def _text(img, s: str, org, scale: float, colour=WHITE, thick: int = 1) -> None:
    cv2.putText(img, s, org, FONT, scale, colour, thick, cv2.LINE_AA)


def draw(img_bgr: np.ndarray, d: HudData) -> np.ndarray:
    """Draw the HUD in place (and return the image). Sizes scale with the frame height."""
    h, w = img_bgr.shape[:2]
    k = h / 480.0
    s = 0.5 * k
    pad = int(8 * k)
    line = int(20 * k)

    # top-left: time, tension gauge, angle
    _panel(img_bgr, 0, 0, int((230 if d.length is None else 300) * k), int(104 * k))
    _text(
        img_bgr, f"t = {d.t:6.2f} s", (pad, pad + line - int(4 * k)), s * 1.2, thick=max(1, int(k))
    )
    _gauge(img_bgr, d, pad, pad + line + int(4 * k), int(210 * k), int(16 * k), s)
    _text(
        img_bgr,
        f"alpha = {math.degrees(d.alpha):5.1f} deg (eq {math.degrees(d.alpha_eq):.0f})"
        + ("" if d.length is None else f"  l = {d.length:4.2f} m"),
        (pad, pad + 4 * line),
        s,
    )
    if d.parted_at is not None:
        # after a break T and alpha are the loose chain's: say so above everything else
        msg = f"TETHER PARTED at t = {d.parted_at:.2f} s"
        (tw, th), _ = cv2.getTextSize(msg, FONT, s * 1.3, max(1, int(2 * k)))
        x, y = pad, int(104 * k) + th + 2 * pad  # under the top-left panel, off the centre
        _panel(img_bgr, x - pad, y - th - pad, x + tw + pad, y + pad)
        _text(img_bgr, msg, (x, y), s * 1.3, (60, 60, 255), max(1, int(2 * k)))

    # top-right: wind arrow
    r = int(38 * k)
    cx, cy = w - r - 2 * pad, r + 2 * pad
    _panel(img_bgr, cx - r - pad, 0, w, cy + r + pad + line)
    cv2.circle(img_bgr, (cx, cy), r, (200, 200, 200), 1, cv2.LINE_AA)
    mag = math.hypot(*d.wind)
    if mag > 1e-3:
        scale = r * min(1.0, mag / 6.0) / mag  # full length at 6 N (the paper's wind)
        tip = (int(cx + d.wind[0] * scale), int(cy - d.wind[1] * scale))
        cv2.arrowedLine(
            img_bgr, (cx, cy), tip, (0, 200, 255), max(2, int(2 * k)), cv2.LINE_AA, tipLength=0.3
        )
    _text(img_bgr, f"wind {mag:4.1f} N", (cx - r, cy + r + line - int(4 * k)), s)

    # bottom-left: the 5x5 rule-activation grid; bottom: the sentence
    if d.activation is not None:
        _grid(img_bgr, np.asarray(d.activation, dtype=float), pad, h - int(150 * k), int(22 * k), s)
    if d.sentence:
        lines = textwrap.wrap(d.sentence, width=max(20, int(w / (9.5 * k))))[:2]
        x0 = int(150 * k) if d.activation is not None else 0
        _panel(img_bgr, x0, h - len(lines) * line - pad, w, h)
        for i, text in enumerate(lines):
            _text(img_bgr, text, (x0 + pad, h - pad - (len(lines) - 1 - i) * line), s * 0.9)
    return img_bgr


def _gauge(img, d: HudData, x: int, y: int, width: int, height: int, s: float) -> None:
    """A horizontal bar from 0 to 2 T_eq: the band shaded, T_eq marked, T filled."""
    full = 2.0 * d.t_eq
    px = lambda v: x + int(width * float(np.clip(v / full, 0.0, 1.0)))  # noqa: E731
    cv2.rectangle(img, (x, y), (x + width, y + height), (90, 90, 90), -1)
    if d.band is not None:
        cv2.rectangle(img, (px(d.band[0]), y), (px(d.band[1]), y + height), (60, 120, 60), -1)
    inside = d.band is None or d.band[0] <= d.tension <= d.band[1]
    colour = (80, 220, 80) if inside else (60, 60, 240)
    cv2.rectangle(img, (x, y + height // 4), (px(d.tension), y + 3 * height // 4), colour, -1)
    cv2.line(img, (px(d.t_eq), y - 2), (px(d.t_eq), y + height + 2), WHITE, 1)
    _text(img, f"T = {d.tension:5.2f} N", (x, y + height + int(18 * s / 0.5)), s)


def _grid(img, act: np.ndarray, x: int, y: int, cell: int, s: float) -> None:
    """Rule activations as a heat grid (white = fully fired), labelled like Table 1."""
    label = int(cell * 1.1)
    _panel(img, 0, y - int(cell * 0.9), x + label + 5 * cell + 4, img.shape[0])
    _text(img, "pitch rules", (x, y - int(cell * 0.25)), s * 0.8)
    for i in range(5):
        _text(img, TERMS[i], (x, y + i * cell + int(cell * 0.7)), s * 0.6)
        _text(img, TERMS[i], (x + label + i * cell + 1, y + 5 * cell + int(cell * 0.7)), s * 0.6)
        for j in range(5):
            v = float(np.clip(act[i, j], 0.0, 1.0)) if act.shape == (5, 5) else 0.0
            colour = tuple(int(c) for c in (40 + 215 * v, 40 + 215 * v, 40 + 180 * v))
            x0, y0 = x + label + j * cell, y + i * cell
            cv2.rectangle(img, (x0, y0), (x0 + cell - 2, y0 + cell - 2), colour, -1)


TRAIL_NEW = np.array((0, 230, 255), float)  # BGR: the trail's newest end, amber
TRAIL_OLD = np.array((120, 150, 140), float)  # and its oldest, near the ground's colour


def draw_overlay(
    img: np.ndarray,
    trail: list[list[int]] | None = None,
    path: list[list[int]] | None = None,
    wind: list[list[int]] | None = None,
) -> np.ndarray:
    """Scene overlays from projected 3-D points (pixels): the rover's path on the ground (thin,
    white), the drone's recent path fading from amber into the ground, and the wind on the drone
    as an arrow from the drone along the force."""
    k = img.shape[0] / 480.0
    if path is not None and len(path) > 1:
        cv2.polylines(
            img, [np.asarray(path, np.int32)], False, (235, 235, 235), max(1, int(k)), cv2.LINE_AA
        )
    if trail is not None and len(trail) > 1:
        pts = np.asarray(trail, np.int32)
        n = len(pts) - 1
        for i in range(n):  # oldest first, so the newest segments are on top
            a = (i + 1) / n
            colour = tuple(int(c) for c in TRAIL_OLD + a * (TRAIL_NEW - TRAIL_OLD))
            thick = max(1, int(round((1 + 2 * a) * k)))
            cv2.line(img, tuple(pts[i]), tuple(pts[i + 1]), colour, thick, cv2.LINE_AA)
    if wind is not None:
        cv2.arrowedLine(
            img,
            tuple(wind[0]),
            tuple(wind[1]),
            (255, 120, 0),
            max(2, int(3 * k)),
            cv2.LINE_AA,
            tipLength=0.25,
        )
    return img
