"""A whole ``unipred learn --proposer llm`` run on Table Clean replays to an identical learned model.

The recorded run asks a scripted chat-completions server on 127.0.0.1 (tests/llm/fake_chat_server.py)
that answers like an LLM would: prose with a fenced PDDL completion of the partial domain
(domains_pddl/table_clean/partial.pddl) in which some predicates are right, one is wrong and one uses
an unknown type, then per-predicate refinements for what the loop asks about. The replay
(``unipred learn --replay RUN``) runs with every network connection refused and must learn the same
model: the same predicates (classifier weights bit for bit), the same operators and samplers, a
byte-identical domain.pddl and ``unipred export`` output, and the same metrics apart from timings.
A replay whose transcript lacks a request stops with the ReplayMiss message, not a traceback.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import torch
from fake_chat_server import FakeChatServer, Reply

from unipred_pddl.learning.model import LearnedModel

KEY = "sk-replay-SECRET-4242"
COMMON = ["--domain", "table_clean", "--demos", "8", "--seed", "0", "--sampler-epochs", "20"]
TIMING = re.compile(r"^tau_|seconds")
REPLAY_ONLY = ("llm_proposer", "llm_replay_of")  # what says which proposer ran, not what it learned

COMPLETION = """Looking at the demonstrations, the robot first takes the toys off the table and drops them
into the box, then pulls the box over, takes the towel out, pushes the box back, wipes the table and
returns the towel. So the state has to say what the robot holds, where the toys are and whether the
box is within reach. Here is the completed domain:

```pddl
(define (domain table-clean)
  (:requirements :strips :typing)
  (:types robot toy box towel table - object)
  (:predicates
    (in-box ?t - toy ?b - box)
    (clean ?tab - table)
    (towel-in-box ?w - towel ?b - box)
    (toy-on ?t - toy ?tab - table)        ; the toy lies on the table
    (grasping ?r - robot ?t - toy)        ; the robot holds the toy
    (free ?r - robot)                     ; nothing in the gripper
    (box-reachable ?r - robot ?b - box)   ; the box is within reach
    (wiping ?r - robot ?w - towel)        ; the towel is in the robot's hand
    (box-full ?b - box)                   ; a toy went into the box
    (wet ?w - towel ?s - surface))

  (:action pick-toy-from-table
    :parameters (?r - robot ?t - toy ?tab - table)
    :precondition (and (free ?r) (toy-on ?t ?tab))
    :effect (and (grasping ?r ?t) (not (toy-on ?t ?tab)) (not (free ?r))))

  (:action place-toy-in-box
    :parameters (?r - robot ?t - toy ?b - box)
    :precondition (grasping ?r ?t)
    :effect (and (in-box ?t ?b) (not (grasping ?r ?t)) (free ?r) (box-full ?b)))

  (:action pull-box
    :parameters (?r - robot ?b - box)
    :precondition (and)
    :effect (box-reachable ?r ?b))

  (:action push-box
    :parameters (?r - robot ?b - box)
    :precondition (box-reachable ?r ?b)
    :effect (not (box-reachable ?r ?b)))

  (:action pick-towel-from-box
    :parameters (?r - robot ?w - towel ?b - box)
    :precondition (and (towel-in-box ?w ?b) (box-reachable ?r ?b))
    :effect (and (wiping ?r ?w) (not (towel-in-box ?w ?b)) (not (box-full ?b))))

  (:action place-towel-in-box
    :parameters (?r - robot ?w - towel ?b - box)
    :precondition (box-reachable ?r ?b)
    :effect (towel-in-box ?w ?b))

  (:action wipe-table
    :parameters (?r - robot ?w - towel ?tab - table)
    :precondition (wiping ?r ?w)
    :effect (and (clean ?tab) (not (wiping ?r ?w)))))
```

The robot can hold only one object at a time, which `free` captures."""

REFINE = {
    "free": ["""The low score suggests the gripper is also busy while the robot carries the towel. Two variants:

```pddl
(:pattern (free ?r - robot)
  (pick-toy-from-table (not (free ?r)))
  (place-toy-in-box (free ?r))
  (pick-towel-from-box (not (free ?r)))
  (place-towel-in-box (free ?r)))
(:pattern (free ?r - robot)
  (pick-toy-from-table (not (free ?r)))
  (place-toy-in-box (free ?r))
  (wipe-table (free ?r)))
```"""],
    "wiping": ["""Maybe the towel stays in hand after wiping and is released only when it goes back into the box:

```pddl
(:pattern (wiping ?r - robot ?w - towel)
  (pick-towel-from-box (wiping ?r ?w))
  (place-towel-in-box (not (wiping ?r ?w))))
(:pattern (wiping ?r - robot ?w - towel)
  (pick-towel-from-box (wiping ?r ?w)))
```"""],
    "box-full": ["""Perhaps the box counts as full only once the towel is back:

```pddl
(:pattern (box-full ?b - box)
  (place-towel-in-box (box-full ?b))
  (pick-towel-from-box (not (box-full ?b))))
```"""],
}
NOTHING = "I don't see a pattern that would score better than the ones already tried."


class ScriptedLLM:
    """Answers the completion prompt with COMPLETION and a refinement prompt with the next answer
    scripted for the predicate under study (then NOTHING, a bad answer the loop logs and survives)."""

    def __init__(self) -> None:
        self.asked: dict[str, int] = {}

    def __call__(self, body: dict[str, Any]) -> Reply:
        user = body["messages"][-1]["content"]
        if "complete the partial PDDL domain" in user:
            return Reply(COMPLETION)
        m = re.search(r"Predicate under study: (\S+),", user)
        if m is None:
            return Reply(NOTHING)
        k = self.asked.get(m[1], 0)
        self.asked[m[1]] = k + 1
        answers = REFINE.get(m[1], [])
        return Reply(answers[k] if k < len(answers) else NOTHING)


# ``unipred`` in a fresh interpreter whose sockets reach only ``allowed`` hosts (none: no network)
_BOOT = """
import socket, sys
allowed = [h for h in sys.argv[1].split(",") if h]
real = socket.socket.connect
def guarded(self, address):
    host = address[0] if isinstance(address, tuple) else address
    if self.family in (socket.AF_INET, socket.AF_INET6) and host not in allowed:
        raise AssertionError(f"unipred tried to connect to {address!r}")
    return real(self, address)
socket.socket.connect = guarded
from unipred_pddl.cli import main
sys.exit(main(sys.argv[2:]))
"""


def unipred(args: list[str], hash_seed: int, allowed: str = "", env: dict[str, str] | None = None,
            ) -> subprocess.CompletedProcess[str]:
    """Each run gets its own PYTHONHASHSEED, so set and dict orders of strings differ between the
    recording and the replay as they would between two shell sessions."""
    environ = {**os.environ, "PYTHONHASHSEED": str(hash_seed), **(env or {})}
    return subprocess.run([sys.executable, "-c", _BOOT, allowed, *args], env=environ, capture_output=True,
                          text=True, timeout=600)


def learn(out: Path, *args: str, hash_seed: int, allowed: str = "",
          env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return unipred(["learn", "--out", str(out), *args, *COMMON], hash_seed, allowed, env)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, FakeChatServer]]:
    run = tmp_path_factory.mktemp("replay_model") / "recorded"
    with FakeChatServer(responder=ScriptedLLM()) as srv:
        r = learn(run, "--proposer", "llm", "--llm-base-url", srv.url, "--llm-model", "scripted-7b",
                  "--llm-api-key-env", "REPLAY_TEST_KEY", hash_seed=1, allowed="127.0.0.1",
                  env={"REPLAY_TEST_KEY": KEY})
    assert r.returncode == 0, r.stderr[-3000:]
    yield run, srv


def _without_timings(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _without_timings(v) for k, v in x.items() if not TIMING.search(k)}
    if isinstance(x, list):
        return [_without_timings(v) for v in x]
    return x


def _model_json(run: Path) -> dict[str, Any]:
    d = json.loads((run / "model" / "model.json").read_text())
    d["meta"].pop("config")  # the run's own LearnConfig: proposer llm vs replay, endpoint vs transcript
    return _without_timings(d)


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _calls(transcript: Path) -> list[dict[str, Any]]:
    rows = [json.loads(line) for line in transcript.read_text().splitlines()]
    return [r for r in rows if r["type"] == "call"]


def test_cli_replay_learns_the_identical_model(recorded, tmp_path: Path) -> None:
    run, srv = recorded
    again = tmp_path / "replayed"
    r = learn(again, "--replay", str(run), hash_seed=2)  # no network at all
    assert r.returncode == 0, r.stderr[-3000:]

    # the recording is a real LLM run: several questions, the key never written anywhere
    transcript = run / "stages" / "invention_partial" / "llm_calls.jsonl"
    rec_calls = _calls(transcript)
    assert len(rec_calls) == len(srv.requests) >= 3
    assert all(q["headers"].get("Authorization") == f"Bearer {KEY}" for q in srv.requests)
    assert not any(KEY.encode() in b for b in _files(run).values())
    # the replay asked exactly the recorded questions, in the recorded order
    rep_calls = _calls(again / "stages" / "invention_partial" / "llm_calls.jsonl")
    assert [c["digest"] for c in rep_calls] == [c["digest"] for c in rec_calls]

    from envs2d import make_env

    given = make_env("table_clean").classifiers()
    a, b = LearnedModel.load(run / "model", given), LearnedModel.load(again / "model", given)
    assert a.basics and [p.name for p in a.basics] == [p.name for p in b.basics]
    log = [json.loads(x) for x in (transcript.parent / "llm_log.jsonl").read_text().splitlines()]
    proposed = {d for e in log for d in e.get("proposed", [])}
    assert all(p.hypothesis.describe() in proposed for p in a.basics)  # every basic came from the "LLM"
    assert any("wet: unknown type surface" in p for e in log for p in e.get("problems", []))
    for pa, pb in zip(a.basics, b.basics, strict=True):
        assert pa.predicate == pb.predicate and pa.hypothesis.key == pb.hypothesis.key
        assert pa.val_loss == pb.val_loss and pa.classifier.threshold == pb.classifier.threshold
        sa, sb = pa.classifier.net.state_dict(), pb.classifier.net.state_dict()
        assert sa and sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)
    assert a.derived == b.derived and a.domain.operators == b.domain.operators
    assert a.samplers.keys() == b.samplers.keys() and a.samplers
    assert all(a.samplers[c].to_json() == b.samplers[c].to_json() for c in a.samplers)
    assert _model_json(run) == _model_json(again)
    assert (run / "model" / "domain.pddl").read_bytes() == (again / "model" / "domain.pddl").read_bytes()
    for name in ("invention_pool/predicates.json", "selection.json"):
        pa_, pb_ = run / "stages" / name, again / "stages" / name
        assert _without_timings(json.loads(pa_.read_text())) == _without_timings(json.loads(pb_.read_text()))

    exported = []
    for seed, src in enumerate((run, again), 4):
        out = tmp_path / f"export-{src.name}"
        e = unipred(["export", str(src), "--out", str(out), "--tasks", "2"], hash_seed=seed)
        assert e.returncode == 0, e.stderr[-3000:]
        exported.append(_files(out))
    assert "domain.pddl" in exported[0] and len(exported[0]) == 3 and exported[0] == exported[1]

    ma = json.loads((run / "metrics.json").read_text())
    mb = json.loads((again / "metrics.json").read_text())
    assert ma["llm_proposer"] == "llm" and mb["llm_proposer"] == "replay"
    assert Path(mb["llm_replay_of"]).resolve() == transcript.resolve()
    assert ma["llm_calls"] == mb["llm_calls"] == len(rec_calls)
    assert ma["selected_predicates"] and ma["selected_predicates"] == mb["selected_predicates"]
    assert any(k.startswith("tau_") for k in ma)
    same = {k: v for k, v in _without_timings(ma).items() if k not in REPLAY_ONLY}
    assert same == {k: v for k, v in _without_timings(mb).items() if k not in REPLAY_ONLY}


def test_a_replay_missing_a_recorded_answer_stops_with_the_replay_miss(recorded, tmp_path: Path) -> None:
    run, _ = recorded
    lines = (run / "stages" / "invention_partial" / "llm_calls.jsonl").read_text().splitlines(keepends=True)
    assert json.loads(lines[0])["type"] == "header" and len(lines) > 3
    cut = tmp_path / "cut"
    cut.mkdir()
    (cut / "llm_calls.jsonl").write_text("".join(lines[:2]))  # only the completion: the refinements are missing
    missing = json.loads(lines[2])["digest"][:12]
    again = tmp_path / "replayed"
    r = learn(again, "--replay", str(cut), hash_seed=3)
    assert r.returncode == 2, r.stderr[-3000:]
    assert f"error: {cut / 'llm_calls.jsonl'}: no recorded answer for request {missing} (it was never recorded)" \
        in r.stderr
    assert "same data, seed and proposer options" in r.stderr and "Traceback" not in r.stderr
    assert not (again / "model").exists() and not (again / "stages" / "invention.json").exists()
    events = [json.loads(x) for x in (again / "stages" / "invention_partial" / "llm_log.jsonl").read_text()
              .splitlines()]
    assert [e["kind"] for e in events] == ["completion", "refine"] and events[-1]["error_kind"] == "replay_miss"
