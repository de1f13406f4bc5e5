"""What a person sees on the view's screenshot: the page's field drawing by its stated contract
(view/static/view.js: the carpet, field plus run-off, scaled uniformly to fit the canvas, centred,
+x right, +y up), worked out here from the field's geometry and the canvas's box alone."""

from __future__ import annotations

import io
import math
from typing import Any

from PIL import Image

YELLOW = (0xFD, 0xD8, 0x35)
BLUE = (0x1E, 0x88, 0xE5)
CARPET = (0x2E, 0x7D, 0x32)
TOLERANCE = 40


def image(png: bytes) -> Image.Image:
    return Image.open(io.BytesIO(png)).convert("RGB")


def to_pixel(field: dict[str, float], box: dict[str, float], x_m: float, y_m: float) -> tuple[float, float]:
    """Where the field point (x, y) m is on the screen, from the canvas's bounding box."""
    scale = min(box["width"] / (field["length_m"] + 2 * field["boundary_m"]),
                box["height"] / (field["width_m"] + 2 * field["boundary_m"]))
    return box["x"] + box["width"] / 2 + x_m * scale, box["y"] + box["height"] / 2 - y_m * scale


def pixels_per_m(field: dict[str, float], box: dict[str, float]) -> float:
    return min(box["width"] / (field["length_m"] + 2 * field["boundary_m"]),
               box["height"] / (field["width_m"] + 2 * field["boundary_m"]))


def near(rgb: tuple[int, ...], colour: tuple[int, int, int]) -> bool:
    return all(abs(a - b) <= TOLERANCE for a, b in zip(rgb, colour, strict=False))


def disc_fraction(img: Image.Image, centre: tuple[float, float], radius_px: float,
                  colour: tuple[int, int, int]) -> float:
    """The fraction of pixels within `radius_px` of `centre` that have `colour`."""
    cx, cy = centre
    r = max(1, int(radius_px))
    inside = hits = 0
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            if dx * dx + dy * dy > radius_px * radius_px:
                continue
            px, py = round(cx + dx), round(cy + dy)
            if 0 <= px < img.width and 0 <= py < img.height:
                inside += 1
                hits += near(img.getpixel((px, py)), colour)
    return hits / inside if inside else 0.0


def lone_robots(state: dict[str, Any], clearance_m: float) -> list[tuple[str, dict[str, Any]]]:
    """The robots (team, robot) with no other robot or the ball within clearance_m: their disc
    is theirs alone on the picture."""
    every = [("ours", r) for r in state["ours"]] + [("theirs", r) for r in state["theirs"]]
    ball = state.get("ball")
    lone = []
    for team, robot in every:
        others = [(o["x"], o["y"]) for _, o in every if o is not robot]
        if ball is not None:
            others.append((ball["x"], ball["y"]))
        if all(math.hypot(robot["x"] - x, robot["y"] - y) > clearance_m for x, y in others):
            lone.append((team, robot))
    return lone
