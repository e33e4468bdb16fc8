"""Drawing 2D scenes with Pillow: a world-to-pixel canvas, image noise and clutter, object crops.

Imported only by env ``render``/``observe`` code, so Pillow stays out of start-up.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageEnhance

from .geometry import Rect

Color = tuple[int, int, int]


class Canvas:
    """The ``world`` rectangle drawn into an image ``width`` pixels wide (height to scale), y up."""

    def __init__(self, world: Rect, width: int = 320, background: Color = (235, 235, 235)) -> None:
        self.world = world
        x0, y0, x1, y1 = world.bounds()
        self.scale = width / (x1 - x0)
        self.size = (width, round((y1 - y0) * self.scale))
        self.image = Image.new("RGB", self.size, background)
        self.draw = ImageDraw.Draw(self.image)

    def px(self, x: float, y: float) -> tuple[float, float]:
        return ((x - self.world.x0) * self.scale, (self.world.y1 - y) * self.scale)

    def bbox_px(self, box: Rect, grow: float = 0.0) -> tuple[int, int, int, int]:
        """Pixel box ``(left, top, right, bottom)`` covering ``box`` grown by ``grow`` world units."""
        x0, y0, x1, y1 = box.bounds(grow)
        ax, ay = self.px(x0, y1)
        bx, by = self.px(x1, y0)
        return (int(np.floor(ax)), int(np.floor(ay)), int(np.ceil(bx)), int(np.ceil(by)))

    def rect(self, cx: float, cy: float, w: float, h: float, fill: Color | None,
             outline: Color | None = None, width: int = 1, angle: float = 0.0) -> None:
        if angle == 0.0:
            self.draw.rectangle(self.bbox_px(Rect(cx, cy, w, h)), fill=fill, outline=outline, width=width)
            return
        c, s = np.cos(angle), np.sin(angle)
        corners = [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]
        self.polygon([(cx + c * x - s * y, cy + s * x + c * y) for x, y in corners], fill, outline, width)

    def polygon(self, pts: Sequence[tuple[float, float]], fill: Color | None,
                outline: Color | None = None, width: int = 1) -> None:
        self.draw.polygon([self.px(x, y) for x, y in pts], fill=fill, outline=outline, width=width)

    def circle(self, cx: float, cy: float, r: float, fill: Color | None, outline: Color | None = None,
               width: int = 1) -> None:
        self.draw.ellipse(self.bbox_px(Rect(cx, cy, 2 * r, 2 * r)), fill=fill, outline=outline, width=width)

    def line(self, pts: Sequence[tuple[float, float]], fill: Color, width_world: float = 0.05) -> None:
        self.draw.line([self.px(x, y) for x, y in pts], fill=fill,
                       width=max(1, round(width_world * self.scale)))

    def text(self, x: float, y: float, s: str, fill: Color = (20, 20, 20)) -> None:
        self.draw.text(self.px(x, y), s, fill=fill)


def jitter_color(c: Color, rng: np.random.Generator, amount: float = 25.0) -> Color:
    v = np.clip(np.asarray(c, float) + rng.normal(0.0, amount, 3), 0, 255)
    return (int(v[0]), int(v[1]), int(v[2]))


def add_clutter(canvas: Canvas, rng: np.random.Generator, n: int, region: Rect) -> None:
    """Distractor shapes (not objects of the task) scattered in ``region``."""
    x0, y0, x1, y1 = region.bounds()
    for _ in range(n):
        x = float(rng.uniform(x0, x1))
        y = float(rng.uniform(y0, y1))
        s = float(rng.uniform(0.1, 0.4))
        r, g, b = (int(v) for v in rng.integers(40, 220, 3))
        if rng.random() < 0.5:
            canvas.rect(x, y, s, s * float(rng.uniform(0.4, 1.5)), (r, g, b), angle=float(rng.uniform(0, np.pi)))
        else:
            canvas.circle(x, y, s / 2, (r, g, b))


def photometric_noise(img: Image.Image, rng: np.random.Generator, pixel_sigma: float = 8.0) -> Image.Image:
    """Global lighting (brightness, contrast, colour cast), a lighting gradient and pixel noise."""
    img = ImageEnhance.Brightness(img).enhance(rng.uniform(0.75, 1.25))
    img = ImageEnhance.Contrast(img).enhance(rng.uniform(0.8, 1.2))
    a = np.asarray(img, dtype=np.float32)
    h, w, _ = a.shape
    cast = rng.uniform(0.9, 1.1, 3)
    gx, gy = rng.uniform(-0.25, 0.25, 2)
    grad = 1.0 + gx * (np.linspace(-0.5, 0.5, w)[None, :]) + gy * (np.linspace(-0.5, 0.5, h)[:, None])
    a = a * cast[None, None, :] * grad[:, :, None] + rng.normal(0.0, pixel_sigma, a.shape)
    return Image.fromarray(np.clip(a, 0, 255).astype(np.uint8))


def crop(img: Image.Image, canvas: Canvas, box: Rect, size: int = 32, pad: float = 0.1) -> np.ndarray:
    """RGB crop of world box ``box`` (padded by ``pad`` world units), resized to ``size``x``size``."""
    left, top, right, bottom = canvas.bbox_px(box, grow=pad)
    right, bottom = max(right, left + 1), max(bottom, top + 1)
    patch = img.crop((left, top, right, bottom)).resize((size, size), Image.Resampling.BILINEAR)
    return np.asarray(patch, dtype=np.uint8)


def save_gif(frames: Sequence[Image.Image], path: Path | str, ms_per_frame: int = 600) -> None:
    frames = list(frames)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=ms_per_frame, loop=0)
