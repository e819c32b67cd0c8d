"""Top-down pictures of the field, to scale: carpet, lines, goals, walls, robots and ball.

``FieldRenderer.draw`` turns a :class:`~ubot_env.world.WorldState` (plus
optional overlays: targets, vision ghosts, trails) into an RGB array that
GIF writers and ``render_mode="rgb_array"`` hand on unchanged. It uses only
Pillow, so it works headless.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ubot_env.params import BallParams, FieldParams, RobotParams
from ubot_env.world import WorldState, robot_outline

CARPET = (34, 110, 52)
LINE = (235, 235, 235)
WALL = (60, 60, 60)
BALL = (255, 140, 0)
BLUE = (40, 90, 230)
YELLOW = (240, 200, 30)
GREY = (150, 150, 150)


@dataclass(frozen=True)
class Ghost:
    """Where somebody believes a thing is: drawn faint (vision, the fused pose)."""

    x: float
    y: float
    theta: float | None = None  # None: a ball


class FieldRenderer:
    """Draws the field and what is on it at ``pixels_per_metre``."""

    def __init__(self, field: FieldParams, ball: BallParams, robots: Sequence[RobotParams],
                 pixels_per_metre: float = 100.0, colours: Sequence[tuple[int, int, int]] = (),
                 labels: Sequence[str] = ()) -> None:
        self.field, self.ball, self.robots = field, ball, tuple(robots)
        self.ppm = pixels_per_metre
        self.width = int(round(2 * (field.wall_half_length + field.wall_thickness) * self.ppm))
        self.height = int(round(2 * (field.wall_half_width + field.wall_thickness) * self.ppm))
        default = [BLUE, BLUE, YELLOW, YELLOW]
        self.colours = list(colours) or [default[i % 4] for i in range(len(self.robots))]
        self.labels = list(labels) or [str(i) for i in range(len(self.robots))]
        self._outlines = [robot_outline(rp, arc_segments=16) for rp in self.robots]
        # Text and the ball stay legible on small frames (a 43 mm ball is 2 px at 100 px/m).
        self._font = ImageFont.load_default(size=max(10, int(round(0.13 * self.ppm))))
        self._ball_px = max(3.0, self.ball.radius * self.ppm)
        self._background = self._draw_background()

    def px(self, x: float, y: float) -> tuple[float, float]:
        """World metres to pixel coordinates (y up on screen)."""
        return self.width / 2 + x * self.ppm, self.height / 2 - y * self.ppm

    def _draw_background(self) -> Image.Image:
        f = self.field
        img = Image.new("RGB", (self.width, self.height), WALL)
        d = ImageDraw.Draw(img)
        d.rectangle([self.px(-f.wall_half_length, f.wall_half_width),
                     self.px(f.wall_half_length, -f.wall_half_width)], fill=CARPET)
        lw = max(1, int(round(0.01 * self.ppm)))
        d.rectangle([self.px(-f.half_length, f.half_width), self.px(f.half_length, -f.half_width)],
                    outline=LINE, width=lw)
        d.line([self.px(0, f.half_width), self.px(0, -f.half_width)], fill=LINE, width=lw)
        r = f.centre_circle_radius
        d.ellipse([self.px(-r, r), self.px(r, -r)], outline=LINE, width=lw)
        for side, colour in ((-1, BLUE), (1, YELLOW)):
            x0 = side * f.half_length
            x1 = side * (f.half_length + f.goal_depth + f.goal_wall_thickness)
            gy = f.goal_width / 2 + f.goal_wall_thickness
            box = [self.px(min(x0, x1), gy), self.px(max(x0, x1), -gy)]
            d.rectangle(box, fill=colour)
            inner = [self.px(min(x0, x1 - side * f.goal_wall_thickness), f.goal_width / 2),
                     self.px(max(x0, x1 - side * f.goal_wall_thickness), -f.goal_width / 2)]
            d.rectangle(inner, fill=tuple(int(c * 0.6) for c in CARPET))
        return img

    def _robot_polygon(self, i: int, x: float, y: float, theta: float) -> list[tuple[float, float]]:
        c, s = math.cos(theta), math.sin(theta)
        return [self.px(x + c * px - s * py, y + s * px + c * py) for px, py in self._outlines[i]]

    def draw(self, state: WorldState, targets: Sequence[tuple[float, float, float] | None] = (),
             ghosts: Sequence[Ghost] = (), trails: Sequence[Sequence[tuple[float, float]]] = (),
             caption: str = "") -> np.ndarray:
        """The picture of ``state`` as an (H, W, 3) uint8 array."""
        img = self._background.copy()
        d = ImageDraw.Draw(img, "RGBA")
        for trail in trails:
            if len(trail) > 1:
                d.line([self.px(x, y) for x, y in trail], fill=(255, 255, 255, 120), width=2)
        for i, target in enumerate(targets):
            if target is None:
                continue
            tx, ty, tt = target
            cx, cy = self.px(tx, ty)
            k = 0.06 * self.ppm
            colour = self.colours[i] + (200,)
            d.line([(cx - k, cy - k), (cx + k, cy + k)], fill=colour, width=2)
            d.line([(cx - k, cy + k), (cx + k, cy - k)], fill=colour, width=2)
            d.line([(cx, cy), self.px(tx + 0.12 * math.cos(tt), ty + 0.12 * math.sin(tt))],
                   fill=colour, width=2)
        for g in ghosts:
            if g.theta is None:
                r = self._ball_px
                cx, cy = self.px(g.x, g.y)
                d.ellipse([cx - r, cy - r, cx + r, cy + r], outline=BALL + (150,), width=1)
            else:
                d.polygon(self._robot_polygon(0, g.x, g.y, g.theta), outline=(255, 255, 255, 110))
        for i in range(state.robot_poses.shape[0]):
            x, y, theta = state.robot_poses[i]
            d.polygon(self._robot_polygon(i, x, y, theta), fill=self.colours[i], outline=(0, 0, 0))
            nose = self.robots[i].front_offset
            tip = self.px(x + nose * math.cos(theta), y + nose * math.sin(theta))
            d.line([self.px(x, y), tip], fill=(0, 0, 0), width=2)
            cx, cy = self.px(x, y)
            off = self.robots[i].radius * self.ppm
            d.text((cx + off, cy - off - self._font.size), self.labels[i], fill=(255, 255, 255),
                   font=self._font)
        bx, by = state.ball[0], state.ball[1]
        r = self._ball_px
        cx, cy = self.px(bx, by)
        d.ellipse([cx - r, cy - r, cx + r, cy + r], fill=BALL, outline=(90, 40, 0))
        if caption:
            d.text((8, 6), caption, fill=(255, 255, 255), font=self._font)
        return np.asarray(img)
