"""Figures for people (title, goal, placed labels, legend, GIF captions) and the observation path
they must leave alone."""

from __future__ import annotations

import hashlib
from itertools import combinations

import numpy as np
import pytest
from PIL import Image

from envs2d import make_env
from envs2d.render import (
    FigureScene,
    Label,
    SceneFigure,
    figure,
    goal_text,
    place_labels,
    rollout_frames,
    scene_of,
    task_figure,
)
from unipred_pddl.data import Action

DOMAINS = ("blocks", "satellites", "tools", "packing", "table_clean", "table_clean_image")


def _overlap(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return min(a[2], b[2]) > max(a[0], b[0]) and min(a[3], b[3]) > max(a[1], b[1])


def test_labels_never_overlap_on_a_crowded_scene() -> None:
    rng = np.random.default_rng(3)
    labels = []
    for i in range(60):  # 60 small objects packed into 300 x 200 px
        x, y = (int(v) for v in rng.integers(0, [290, 190]))
        labels.append(Label(f"object{i}", (x, y, x + 10, y + 10)))
    labels.append(Label("table", (0, 0, 300, 200), background=True))
    bounds = (-40, -40, 340, 240)
    placed = place_labels(labels, bounds)
    boxes = [b for b in placed if b is not None]
    assert len(boxes) > 20  # most find a spot; the rest are listed beside the scene
    for a, b in combinations(boxes, 2):
        assert not _overlap(a, b)
    for box in boxes:
        assert bounds[0] <= box[0] and box[2] <= bounds[2] and bounds[1] <= box[1] and box[3] <= bounds[3]
        assert not any(_overlap(box, lab.box) for lab in labels if not lab.background)
    # the figure lists the labels without a spot beside the scene, so it is wider than scene and margins
    img = figure(SceneFigure(Image.new("RGB", (600, 200)), labels), "crowded", "on(a, b)")
    assert img.size[0] > 600 + 2 * 44


def test_goal_is_written_out() -> None:
    assert goal_text([("in-box", "toy0", "box0"), ("clean", "table0")]) in (
        "in-box(toy0, box0) ∧ clean(table0)", "in-box(toy0, box0) & clean(table0)")


@pytest.mark.parametrize("domain", DOMAINS)
def test_every_domain_renders_a_titled_figure_deterministically(domain: str) -> None:
    env = make_env(domain)
    task = env.sample_task("test", np.random.default_rng(0))
    plain = env.render(task.init)
    fig = task_figure(env, task)
    assert fig.size[0] >= 640 and fig.size[1] > plain.size[1]  # title, goal and legend around the scene
    assert np.array_equal(np.asarray(fig), np.asarray(task_figure(env, task)))
    top = np.asarray(fig)[:60]
    assert (top < 100).any()  # the title and the goal are drawn above the scene
    assert isinstance(env, FigureScene)
    scene = scene_of(env, task.init)
    assert scene.legend and {lab.text.split()[0] for lab in scene.labels} >= {o.name for o in task.objects}


def test_gif_frames_carry_step_and_action() -> None:
    env = make_env("blocks")
    task = env.sample_task("train", np.random.default_rng(0))
    robot = task.init.objects_of_type("robot")[0].name
    acts = [Action("pick-from-table", (robot, task.init.objects_of_type("block")[0].name), (0.0,))]
    states = env.rollout(task.init, acts)
    frames = rollout_frames(env, task, states, acts)
    assert len(frames) == 2 and frames[0].size == frames[1].size
    strip = np.asarray(frames[-1])[-40:]
    assert (strip != 255).any() and len({tuple(p) for p in strip.reshape(-1, 3)}) > 2  # a non-empty caption
    assert not np.array_equal(np.asarray(frames[0])[-40:], strip)


# Observation crops (what learning reads) must not change when figures change: a digest of the
# crops and plain renders of two test tasks, recorded before figures existed. If a task sampler
# or the drawing of observations changes on purpose, record the new digest here.
OBSERVATION_DIGESTS = {
    "table_clean_image": "97ceae5d5f71ccc1d57bbe987abdc23e45b9d1dc1734df7ddc9b16613866e402",
    "packing": "c48fc5831b6af1d4dfe30b584ad99cc81df3a8ca50f1a2885015e7efa1cade8f",  # crops without the robot
}


@pytest.mark.parametrize("domain", sorted(OBSERVATION_DIGESTS))
def test_observation_crops_are_unchanged(domain: str) -> None:
    env = make_env(domain)
    h = hashlib.sha256()
    for k in range(2):
        task = env.sample_task("test", np.random.default_rng([0, k]))
        task_figure(env, task)  # drawing a figure first must not leak into the observation
        obs = env.observe(task.init)
        for name in sorted(obs.crops):
            h.update(name.encode())
            h.update(np.ascontiguousarray(obs.crops[name]).tobytes())
        h.update(np.asarray(env.render(task.init)).tobytes())
    assert h.hexdigest() == OBSERVATION_DIGESTS[domain]
