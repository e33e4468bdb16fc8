"""Drawing 2D scenes with Pillow: a world-to-pixel canvas, image noise and clutter, object crops.

Imported only by env ``render``/``observe`` code, so Pillow stays out of start-up.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np
from PIL import Image, ImageDraw, ImageEnhance, ImageFont

from .geometry import Rect

if TYPE_CHECKING:
    from unipred_pddl.data import Action, State

    from .base import Env, EnvTask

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


def save_gif(frames: Sequence[Image.Image], path: Path | str, ms_per_frame: int = 900) -> None:
    """An animated GIF of ``frames`` (looping; the last frame is held three times as long)."""
    frames = list(frames)
    durations = [ms_per_frame] * (len(frames) - 1) + [3 * ms_per_frame]
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=durations, loop=0, optimize=True)


# -- figures for people: title, goal, placed labels, legend, caption ---------------------------
#
# Two paths, on purpose: an env's ``render(state)`` is the plain scene (image-observation domains
# cut their crops from it or from the same drawing code), and ``figure`` below draws a *copy* of a
# scene with the annotations a reader needs. Nothing here is ever drawn into an observation.

PixelBox = tuple[int, int, int, int]
"""``(left, top, right, bottom)`` in pixels, right and bottom exclusive."""

INK: Color = (25, 25, 25)
PAPER: Color = (255, 255, 255)


@dataclass(frozen=True)
class Label:
    """The name (and short state) of one object, to be placed next to its pixel box ``box``.

    A ``background`` object (a table, a board, a box holding things) may carry its label inside
    its box, and other labels may cover it; any other object's box is kept free of labels."""

    text: str
    box: PixelBox
    color: Color = INK
    background: bool = False


@dataclass(frozen=True)
class LegendEntry:
    """One glyph of the legend: a swatch (``square``, ``circle``, ``ring`` or ``line``) and what it means."""

    text: str
    fill: Color | None
    outline: Color | None = None
    shape: str = "square"


@dataclass
class SceneFigure:
    """A scene drawn for a figure (never an observation), the objects to label and the legend."""

    image: Image.Image
    labels: list[Label] = field(default_factory=list)
    legend: list[LegendEntry] = field(default_factory=list)
    note: str = ""  # one line under the legend, e.g. what the picture is


@lru_cache(maxsize=4)
def _font_file(bold: bool) -> str | None:
    """DejaVu Sans (it has ``∧``) from the system or from matplotlib's data, found without importing
    matplotlib; ``None`` when neither is there."""
    import importlib.util

    name = "DejaVuSans-Bold.ttf" if bold else "DejaVuSans.ttf"
    places = [Path("/usr/share/fonts/truetype/dejavu"), Path("/usr/share/fonts/dejavu")]
    spec = importlib.util.find_spec("matplotlib")
    if spec is not None and spec.origin:
        places.append(Path(spec.origin).parent / "mpl-data" / "fonts" / "ttf")
    for folder in places:
        if (folder / name).is_file():
            return str(folder / name)
    return None


@lru_cache(maxsize=8)
def font(size: int = 13, bold: bool = False) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """DejaVu Sans at ``size`` px, else Pillow's bundled font (which lacks ``∧``: see ``and_sign``)."""
    path = _font_file(bold)
    return ImageFont.truetype(path, size) if path else ImageFont.load_default(size=size)


def and_sign() -> str:
    """The conjunction sign a goal is written with: ``∧`` where the font has it, else ``&``."""
    return "∧" if _font_file(False) else "&"


def text_size(s: str, size: int = 13) -> tuple[int, int]:
    left, _top, right, bottom = font(size).getbbox(s)
    return int(right - min(left, 0)), int(bottom)


def _overlap(a: PixelBox, b: PixelBox) -> int:
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    return w * h if w > 0 and h > 0 else 0


def _inside(a: PixelBox, bounds: PixelBox) -> bool:
    return a[0] >= bounds[0] and a[1] >= bounds[1] and a[2] <= bounds[2] and a[3] <= bounds[3]


def _candidates(box: PixelBox, w: int, h: int, background: bool) -> list[PixelBox]:
    """Spots for a ``w`` x ``h`` label around ``box``: beside, above, below, the corners, then
    farther out; a background object's label may also sit inside its top and bottom edges."""
    left, t, r, b = box
    cx, cy = (left + r) // 2, (t + b) // 2
    out: list[PixelBox] = []
    if background:
        for x, y in ((left + 3, t + 3), (r - 3 - w, t + 3), (left + 3, b - 3 - h), (r - 3 - w, b - 3 - h)):
            out.append((x, y, x + w, y + h))
    for gap in (2, 8, 18, 32, 52):
        spots = ((r + gap, cy - h // 2), (cx - w // 2, t - gap - h), (left - gap - w, cy - h // 2),
                 (cx - w // 2, b + gap), (r + gap, t - gap - h), (left - gap - w, t - gap - h),
                 (r + gap, b + gap), (left - gap - w, b + gap))
        out.extend((x, y, x + w, y + h) for x, y in spots)
    return out


def place_labels(labels: Sequence[Label], bounds: PixelBox, size: int = 13, pad: int = 2) -> list[PixelBox | None]:
    """A box for every label, in order, that overlaps no earlier label, no non-background object
    and stays inside ``bounds``; ``None`` where no spot around the object is free (the caller then
    lists that label in a margin). Greedy and deterministic: the first free candidate wins."""
    objects = [lab.box for lab in labels if not lab.background]
    placed: list[PixelBox] = []
    out: list[PixelBox | None] = []
    for lab in labels:
        w, h = text_size(lab.text, size)
        w, h = w + 2 * pad, h + 2 * pad
        spot = None
        for c in _candidates(lab.box, w, h, lab.background):
            if _inside(c, bounds) and not any(_overlap(c, p) for p in placed) \
                    and not any(_overlap(c, o) for o in objects):
                spot = c
                break
        if spot is not None:
            placed.append(spot)
        out.append(spot)
    return out


def goal_text(goal: Iterable[Sequence[str]]) -> str:
    """``in-box(toy0, box0) ∧ clean(table0)`` for goal atoms ``(name, *args)``."""
    atoms = [f"{g[0]}({', '.join(g[1:])})" for g in goal]
    return f" {and_sign()} ".join(atoms) if atoms else "(none)"


def wrap(s: str, width_px: int, size: int = 13, breaks: str = " ") -> list[str]:
    """``s`` broken at spaces (after ``∧`` for a goal) into lines at most ``width_px`` wide."""
    words = s.split(breaks)
    lines: list[str] = []
    cur = ""
    for word in words:
        trial = f"{cur}{breaks}{word}" if cur else word
        if cur and text_size(trial, size)[0] > width_px:
            lines.append(cur)
            cur = word
        else:
            cur = trial
    if cur or not lines:
        lines.append(cur)
    return lines


def _swatch(draw: ImageDraw.ImageDraw, x: int, y: int, e: LegendEntry, s: int = 12) -> None:
    box = (x, y, x + s, y + s)
    if e.shape == "circle":
        draw.ellipse(box, fill=e.fill, outline=e.outline or INK)
    elif e.shape == "ring":
        draw.ellipse(box, fill=e.fill, outline=e.outline or INK, width=2)
    elif e.shape == "line":
        draw.line((x, y + s // 2, x + s, y + s // 2), fill=e.fill or INK, width=3)
    else:
        draw.rectangle(box, fill=e.fill, outline=e.outline or INK)


def _legend_rows(legend: Sequence[LegendEntry], width: int, size: int) -> list[list[tuple[int, LegendEntry]]]:
    rows: list[list[tuple[int, LegendEntry]]] = [[]]
    x = 0
    for e in legend:
        w = 12 + 5 + text_size(e.text, size)[0] + 16
        if rows[-1] and x + w > width:
            rows.append([])
            x = 0
        rows[-1].append((x, e))
        x += w
    return rows if rows[0] else []


def figure(scene: SceneFigure, title: str, goal: str, caption: Sequence[str] = (),
           caption_color: Color = INK, min_width: int = 640) -> Image.Image:
    """The annotated picture: title and goal above, the scene with its labels placed so that they
    do not collide, labels without a free spot listed at the side with a leader line, the legend
    and an optional caption strip (a GIF frame's step and action) below."""
    small, big = 13, 17
    margin = 44  # room around the scene for labels of objects at its edge
    sw, sh = scene.image.size
    scene_x = margin
    labels_at = place_labels(scene.labels, (-scene_x, -margin, sw + margin, sh + margin), small)
    unplaced = [lab for lab, at in zip(scene.labels, labels_at, strict=True) if at is None]
    side_w = max((text_size(lab.text, small)[0] + 12 for lab in unplaced), default=0)
    width = max(min_width, sw + 2 * margin + side_w)
    text_w = width - 24
    goal_lines = wrap("goal: " + goal, text_w, small, breaks=" ")
    rows = _legend_rows(scene.legend, text_w, small)
    line_h = small + 5
    top = 10 + big + 8 + line_h * len(goal_lines) + 6
    scene_top = top + margin
    legend_top = scene_top + sh + margin
    note_h = line_h if scene.note else 0
    caption_top = legend_top + line_h * len(rows) + note_h + 8
    height = caption_top + (line_h * len(caption) + 12 if caption else 0)

    img = Image.new("RGB", (width, height), PAPER)
    draw = ImageDraw.Draw(img)
    draw.text((12, 10), title, fill=INK, font=font(big, bold=True))
    for i, line in enumerate(goal_lines):
        draw.text((12, 10 + big + 8 + i * line_h), line, fill=(40, 40, 110), font=font(small))
    img.paste(scene.image, (scene_x, scene_top))
    draw.rectangle((scene_x - 1, scene_top - 1, scene_x + sw, scene_top + sh), outline=(120, 120, 120))

    def shift(b: PixelBox) -> PixelBox:
        return (b[0] + scene_x, b[1] + scene_top, b[2] + scene_x, b[3] + scene_top)

    for lab, at in zip(scene.labels, labels_at, strict=True):
        if at is None:
            continue
        box = shift(at)
        obj = shift(lab.box)
        far = _overlap((box[0] - 6, box[1] - 6, box[2] + 6, box[3] + 6), obj) == 0 and not lab.background
        if far and _gap(box, obj) > 10:
            draw.line((*_nearest(box, obj), *_centre(obj)), fill=(90, 90, 90), width=1)
        draw.rectangle(box, fill=(255, 255, 250), outline=lab.color)
        draw.text((box[0] + 2, box[1] + 2), lab.text, fill=lab.color, font=font(small))
    side_x = scene_x + sw + margin + 4
    for i, lab in enumerate(unplaced):
        y = scene_top + i * line_h
        obj = shift(lab.box)
        draw.line((side_x - 2, y + line_h // 2, *_centre(obj)), fill=(150, 150, 150), width=1)
        draw.text((side_x, y), lab.text, fill=lab.color, font=font(small))
    for r, row in enumerate(rows):
        y = legend_top + r * line_h
        for x, e in row:
            _swatch(draw, 12 + x, y + 2, e)
            draw.text((12 + x + 17, y), e.text, fill=INK, font=font(small))
    if scene.note:
        draw.text((12, legend_top + len(rows) * line_h), scene.note, fill=(90, 90, 90), font=font(small))
    if caption:
        draw.rectangle((0, caption_top, width, height), fill=(238, 238, 245))
        for i, line in enumerate(caption):
            draw.text((12, caption_top + 6 + i * line_h), line, fill=caption_color, font=font(small))
    return img


def _centre(b: PixelBox) -> tuple[int, int]:
    return ((b[0] + b[2]) // 2, (b[1] + b[3]) // 2)


def _nearest(b: PixelBox, to: PixelBox) -> tuple[int, int]:
    cx, cy = _centre(to)
    return (min(max(cx, b[0]), b[2]), min(max(cy, b[1]), b[3]))


def _gap(a: PixelBox, b: PixelBox) -> int:
    dx = max(b[0] - a[2], a[0] - b[2], 0)
    dy = max(b[1] - a[3], a[1] - b[3], 0)
    return max(dx, dy)


@runtime_checkable
class FigureScene(Protocol):
    """An env that can draw its scene for a figure (larger, with labels and a legend)."""

    def figure_scene(self, state: State) -> SceneFigure: ...


def scene_of(env: Env, state: State) -> SceneFigure:
    """The env's figure scene, or its plain render without labels for an env that has none."""
    if isinstance(env, FigureScene):
        return env.figure_scene(state)
    return SceneFigure(env.render(state))


def task_title(env: Env, task: EnvTask, seed: int | None = None) -> str:
    """``table_clean · test task test-toys-in-box (seed 0)``: the domain, the split, the task."""
    name = task.name if task.split in task.name else f"{task.split} {task.name}".strip()
    at = f" (seed {seed})" if seed is not None else ""
    return f"{env.name} · task {name}{at}" if task.name else f"{env.name} · {task.split} task{at}"


def task_figure(env: Env, task: EnvTask, state: State | None = None, caption: Sequence[str] = (),
                caption_color: Color = INK, title: str | None = None) -> Image.Image:
    """``figure`` of ``state`` (default the task's initial state) titled by the task, with its goal."""
    scene = scene_of(env, task.init if state is None else state)
    return figure(scene, title or task_title(env, task), goal_text(task.goal), caption, caption_color)


def rollout_frames(env: Env, task: EnvTask, states: Sequence[State], actions: Sequence[Action],
                   title: str | None = None) -> list[Image.Image]:
    """One figure per state of a rollout, captioned with the step number and the action that led
    there (``3/12 pick-toy-from-table(robot, toy1, table)``); the last frame says whether the goal
    holds. All frames have the same size."""
    n = len(actions)
    frames: list[Image.Image] = []
    for i, s in enumerate(states):
        if i == 0:
            cap = [f"0/{n} initial state", ""]
        else:
            a = actions[i - 1]
            cap = [f"{i}/{n} {a.controller}({', '.join(a.objects)})", ""]
        color = INK
        if i == len(states) - 1:
            reached = env.goal_reached(s, task.goal)
            cap[1] = "goal reached" if reached else "goal NOT reached"
            color = (20, 120, 40) if reached else (180, 30, 30)
        frames.append(task_figure(env, task, s, cap, color, title))
    return _same_size(frames)


def _same_size(frames: list[Image.Image]) -> list[Image.Image]:
    w = max(f.size[0] for f in frames)
    h = max(f.size[1] for f in frames)
    out = []
    for f in frames:
        if f.size != (w, h):
            g = Image.new("RGB", (w, h), PAPER)
            g.paste(f, (0, 0))
            f = g
        out.append(f)
    return out
