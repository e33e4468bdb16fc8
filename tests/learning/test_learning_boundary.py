"""Learning never sees an environment: no module of ``unipred_pddl.learning`` imports ``envs2d``
(where the oracle and the hidden simulator state live), and what learning receives of a domain
(``GivenDomain``) has no way to reach an oracle."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import unipred_pddl.learning as learning
from unipred_pddl.data import GivenDomain

LEARNING = Path(learning.__file__).parent


def _imports(path: Path) -> set[str]:
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def test_no_learning_module_imports_the_environments() -> None:
    files = sorted(LEARNING.rglob("*.py"))
    assert len(files) > 20
    bad = {str(f.relative_to(LEARNING)): sorted(m for m in _imports(f) if m.split(".")[0] == "envs2d")
           for f in files}
    assert not {k: v for k, v in bad.items() if v}


def test_the_given_domain_carries_no_oracle() -> None:
    from envs2d.registry import make_env

    given = make_env("table_clean").given_domain()
    names = {f.name for f in dataclasses.fields(GivenDomain)}
    assert names == {"name", "types", "controllers", "given_predicates", "given_classifiers", "partial_pddl_path"}
    assert not any("oracle" in n for n in dir(given))
    assert set(given.given_classifiers) == {p.name for p in given.given_predicates}


ORACLE_NAMES = {"oracle", "OracleSolver", "Oracle", "ORACLE_CLASSIFIERS", "ORACLE_SAMPLERS", "oracle_pddl_path"}


def _oracle_uses(path: Path) -> list[str]:
    """Code (not text) of ``path`` that reaches an oracle: ``x.oracle()``, ``OracleSolver``, the
    oracle classifier and sampler tables, the oracle PDDL path."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Attribute) and node.attr in ORACLE_NAMES:
            out.append(f"line {node.lineno}: .{node.attr}")
        elif isinstance(node, ast.Name) and node.id in ORACLE_NAMES:
            out.append(f"line {node.lineno}: {node.id}")
        elif isinstance(node, ast.ImportFrom) and node.module and "oracle" in node.module:
            out.append(f"line {node.lineno}: from {node.module}")
    return out


def test_no_learning_module_reaches_an_oracle() -> None:
    bad = {str(f.relative_to(LEARNING)): _oracle_uses(f) for f in sorted(LEARNING.rglob("*.py"))}
    assert not {k: v for k, v in bad.items() if v}


def test_outside_evaluation_the_oracle_only_makes_demonstrations() -> None:
    """``envs2d.oracle`` is imported for its solver and classifiers in ``unipred_pddl/eval`` (and by
    the CLI's oracle and eval commands, and the experiment runner's ``oracle`` method, the upper
    bound of a grid); elsewhere only its demonstration makers are imported."""
    root = LEARNING.parent
    demos = {"demo_source", "collect_demos"}
    bad = {}
    for f in sorted(root.rglob("*.py")):
        rel = f.relative_to(root)
        if rel.parts[0] in ("eval", "cli", "experiment"):
            continue
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.ImportFrom) and node.module == "envs2d.oracle":
                names = {a.name for a in node.names} - demos
                if names:
                    bad[str(rel)] = sorted(names)
    assert not bad
