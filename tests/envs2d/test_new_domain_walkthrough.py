"""docs/new_domain.md's walkthrough, run as written: a user's domain from an empty folder to eval
numbers, exported PDDL and a plan, from outside the package.

The commands are read from the page's first ``console`` block (lines starting with ``$ ``), so the
page and this test cannot drift apart. Only the two files a user writes (``sort_env.py`` and
``oracle.pddl``) are copied from ``examples/new_domain``; ``partial.pddl`` is made by the page's
own ``unipred partial-pddl`` step. ``PYTHONPATH`` holds only this checkout (so its code is the one
that runs), never the user's folder: ``eval`` and ``export`` must find the env module from what the
model recorded.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "new_domain.md"
EXAMPLE = ROOT / "examples" / "new_domain"
USER_FILES = ("sort_env.py", "oracle.pddl")


def doc_commands() -> list[str]:
    """The ``$ `` lines of the first ``console`` code block of docs/new_domain.md."""
    block = re.search(r"```console\n(.*?)```", DOC.read_text(), re.S)
    assert block is not None, f"{DOC}: no ```console block"
    return [line[2:].strip() for line in block.group(1).splitlines() if line.startswith("$ ")]


def unipred() -> list[str]:
    """The virtual environment's ``unipred`` (the project's own install in a fresh clone)."""
    script = Path(sys.executable).with_name("unipred")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "unipred_pddl.cli"]


def test_the_page_lists_the_whole_road() -> None:
    verbs = [shlex.split(c)[1] for c in doc_commands() if c.startswith("unipred ")]
    assert verbs == ["partial-pddl", "demos", "learn", "eval", "export", "plan"]


def test_walkthrough_runs_as_written(tmp_path: Path) -> None:
    work = tmp_path / "work"
    (work / "sort").mkdir(parents=True)
    for name in USER_FILES:
        shutil.copy(EXAMPLE / name, work / "sort" / name)
    env = {k: v for k, v in os.environ.items() if not k.startswith("UNIPRED_LLM")}
    env.update(PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1", COLUMNS="120")
    cwd = work
    outputs: dict[str, str] = {}
    for command in doc_commands():
        argv = shlex.split(command, comments=True)
        if argv[0] == "cd":
            cwd = (cwd / argv[1]).resolve()
            assert cwd.is_dir(), command
            continue
        assert argv[0] == "unipred", f"the walkthrough runs only unipred commands: {command}"
        proc = subprocess.run([*unipred(), *argv[1:]], cwd=cwd, env=env, capture_output=True, text=True,
                              timeout=300, check=False)
        said = proc.stdout + proc.stderr
        assert proc.returncode == 0, f"$ {command}\n{said}"
        assert "Traceback" not in said, f"$ {command}\n{said}"
        outputs[argv[1]] = said
    assert (work / "sort" / "partial.pddl").is_file()
    # eval and export ran outside the env's folder and said which env they built
    assert "environment: sort (sort_env:SortEnv), imported from" in outputs["eval"]
    assert re.search(r"\| sort \| test \| 2 \| \d \|", outputs["eval"])
    assert "(drop robot" in outputs["plan"]
    # the record that made that possible: what was typed at learn, and where the module imported from
    from unipred_pddl.learning.model import LearnedModel

    model = LearnedModel.load(work / "sort" / "runs" / "first" / "model")
    assert model.env_spec == {"spec": "sort_env:SortEnv", "kind": "module", "name": "sort",
                              "import_root": str((work / "sort").resolve())}
    assert model.summary()["env_spec"] == model.env_spec

