"""``unipred learn``, ``unipred eval`` and ``unipred export``: the learning pipeline from the shell.

torch, numpy and the environments are imported inside the commands (start-up stays light).
Exit codes: 0 done, 1 failed (a stage raised, invention accepted no predicate), 2 bad input.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, TypeVar

import typer

from unipred_pddl.errors import EXIT_BAD_INPUT, EXIT_FAILED

if TYPE_CHECKING:
    from envs2d import Env
    from unipred_pddl.learning.bilevel import BilevelConfig
    from unipred_pddl.learning.config import LearnConfig

C = TypeVar("C")


def _err(msg: str, code: int = EXIT_BAD_INPUT) -> typer.Exit:
    print(f"error: {msg}", file=sys.stderr)
    return typer.Exit(code)


def _internal(err: BaseException, log: Path) -> typer.Exit:
    """An unexpected exception: its traceback goes to ``log`` (appended) and the exit code is 1,
    so a bug is never reported as bad input."""
    import traceback

    text = "".join(traceback.format_exception(err))
    try:
        with open(log, "a") as fh:
            fh.write(text)
        where = f"; traceback in {log}"
    except OSError:
        print(text, file=sys.stderr)
        where = ""
    return _err(f"internal error: {type(err).__name__}: {err}{where}", EXIT_FAILED)


def _env(domain: str) -> Env:
    from envs2d import UnknownEnvError, make_env

    try:
        return make_env(domain)
    except UnknownEnvError as e:
        raise _err(str(e)) from None


def _model_env(run: Path, domain: str | None) -> Env:
    """The environment of the run's model: ``--domain`` when given, else the one the model records
    (built again from what was given to ``learn``); says on stderr which one it builds."""
    from unipred_pddl.api import model_env

    return model_env(run / "model", domain, announce=lambda line: print(line, file=sys.stderr))


_DOMAIN_OVERRIDE_HELP = ("environment to build instead of the one the model records (a name, an entry point or "
                         "module:Class)")


# Flags that set an option of the config tree: parameter name -> its path in ``LearnConfig``.
# A flag the user did not give is None and leaves the config file's (or the default) value alone.
FLAG_PATHS = {
    "domain": "data.domain", "data": "data.data", "demos": "data.demos", "probes": "data.probes",
    "probe_walk": "data.probe_walk", "proposer": "proposer.name",
    "seed": "seed", "derived_aware": "selection.derived_aware", "sampler_epochs": "samplers.epochs",
    "epochs": "invention.train.epochs", "auto_encoders": "invention.auto_encoders",
    "image_encoder": "invention.image_encoder",
    "target": "invention.target", "max_trainings": "invention.max_trainings",
    "no_completion": "proposer.llm.no_completion", "no_feedback": "proposer.llm.no_feedback",
    "single_shot": "proposer.llm.single_shot", "no_semantics": "proposer.llm.no_semantics",
    "llm_base_url": "proposer.endpoint.base_url", "llm_model": "proposer.endpoint.model",
    "llm_api_key_env": "proposer.endpoint.api_key_env", "llm_timeout": "proposer.endpoint.timeout_s",
    "llm_max_calls": "proposer.endpoint.max_calls", "llm_max_tokens": "proposer.endpoint.max_total_tokens",
    "llm_max_seconds": "proposer.endpoint.max_seconds", "replay": "proposer.transcript",
}
# The effective defaults the help texts state (tests/cli/test_learn_config.py checks them against the tree).
DEFAULTS = {"domain": "table_clean", "demos": 50, "probes": 0, "probe_walk": 1, "seed": 0, "derived_aware": True,
            "sampler_epochs": 250, "epochs": 100, "auto_encoders": True, "image_encoder": "builtin"}


def learn_cmd(
    out: Annotated[Path | None, typer.Option(help="run folder (created; a rerun resumes it)")] = None,
    config: Annotated[Path | None, typer.Option(
        "--config", help="config file: TOML, or JSON such as a run's config.json; flags override it")] = None,
    set_: Annotated[list[str] | None, typer.Option(
        "--set", metavar="KEY=VALUE",
        help="set any option of the config tree, e.g. --set invention.train.lr=1e-3 (VALUE in TOML syntax; "
             "repeatable; overrides the file, named flags override it)")] = None,
    print_config: Annotated[bool, typer.Option(
        "--print-config", help="print the resolved config (JSON, as config.json) and exit")] = False,
    domain: Annotated[str | None, typer.Option(
        help="environment name (see `unipred envs`) or module:Class (default: table_clean)")] = None,
    data: Annotated[Path | None, typer.Option(help="dataset folder; default: generate --demos oracle demos")] = None,
    demos: Annotated[int | None, typer.Option(
        help="oracle demonstrations to generate when --data is not given (default: 50)")] = None,
    probes: Annotated[int | None, typer.Option(
        help="random controller tries to record per generated demonstration, whatever they do; operators drop "
             "preconditions that tries which had their effects show unneeded (not the paper's setting) "
             "(default: 0)")] = None,
    probe_walk: Annotated[int | None, typer.Option(
        help="the probes come in walks of this many tries, each from the state the last one left "
             "(default: 1)")] = None,
    proposer: Annotated[str | None, typer.Option(
        help="enumerate | offline | llm | replay | auto (default: auto: llm when an endpoint is set "
             "(--llm-base-url, UNIPRED_LLM_BASE_URL), else offline)")] = None,
    seed: Annotated[int | None, typer.Option(help="seed of demos, classifier training, samplers (default: 0)")] = None,
    derived_aware: Annotated[bool | None, typer.Option(
        "--derived-aware/--no-derived-aware",
        help="derived-aware selection (off: the prior-work ablation) (default: derived-aware)")] = None,
    epochs: Annotated[int | None, typer.Option(help="training epochs of each classifier (default: 100)")] = None,
    auto_encoders: Annotated[bool | None, typer.Option(
        "--auto-encoders/--no-auto-encoders",
        help="per-type encoders chosen from the data: pointnet for a type with point sets, the image encoder "
             "for a type with crops, vector otherwise (default: on)")] = None,
    encoder: Annotated[list[str] | None, typer.Option(
        "--encoder", metavar="TYPE=KIND",
        help="embed objects of TYPE with KIND: vector | pointnet | cnn | builtin (repeatable; overrides the choice "
             "from the data)")] = None,
    image_encoder: Annotated[str | None, typer.Option(
        help="encoder of types with image crops: builtin (the shipped frozen encoder), builtin:FILE (weights of "
             "`unipred pretrain-encoder`), dino:FILE (local DINO-style weights, frozen) or cnn (trained with each "
             "classifier) (default: builtin)")] = None,
    target: Annotated[int | None, typer.Option(
        help="stop invention once this many predicates are accepted (default: until the proposer is done)")] = None,
    max_trainings: Annotated[int | None, typer.Option(
        help="classifier trainings of invention at most (default: no cap)")] = None,
    sampler_epochs: Annotated[int | None, typer.Option(help="training epochs of each sampler (default: 250)")] = None,
    no_completion: Annotated[bool | None, typer.Option("--no-completion", help="llm: skip PDDL completion")] = None,
    no_feedback: Annotated[bool | None, typer.Option("--no-feedback", help="llm: no scores in the prompts")] = None,
    single_shot: Annotated[bool | None, typer.Option("--single-shot", help="llm: one proposal round only")] = None,
    no_semantics: Annotated[bool | None, typer.Option("--no-semantics", help="llm: neutral names in prompts")] = None,
    llm_base_url: Annotated[str | None, typer.Option(
        help="OpenAI-compatible endpoint (llm proposer) (default: UNIPRED_LLM_BASE_URL)")] = None,
    llm_model: Annotated[str | None, typer.Option(
        help="model name at that endpoint (default: UNIPRED_LLM_MODEL)")] = None,
    llm_api_key_env: Annotated[str | None, typer.Option(help="environment variable holding the API key")] = None,
    llm_timeout: Annotated[float | None, typer.Option(
        help="seconds one HTTP try may take, connect to last byte (default: 120)")] = None,
    llm_max_calls: Annotated[int | None, typer.Option(
        help="HTTP tries this run may make, retries included (0: no limit) (default: 200)")] = None,
    llm_max_tokens: Annotated[int | None, typer.Option(
        help="tokens this run may spend, prompts and answers (0: no limit) (default: 2000000)")] = None,
    llm_max_seconds: Annotated[float | None, typer.Option(
        help="seconds this run may spend waiting for the LLM, backoff included (0: no limit) (default: 1800)")] = None,
    allow_empty_pool: Annotated[bool, typer.Option(
        "--allow-empty-pool", help="build a model even when invention accepted no predicate")] = False,
    replay: Annotated[Path | None, typer.Option(
        help="replay the LLM transcript of this run folder, no network (give the run's config, e.g. "
             "--config RUN/config.json)")] = None,
) -> None:
    """Learn predicates, operators and samplers from demonstrations into a run folder.

    Options come from the config file (--config), then --set, then the named flags; what none of them gives takes its default (each option's help states it). The resolved config is written to RUN/config.json, which --config accepts back (examples/configs/table_clean.toml shows every section)."""  # noqa: E501 (typer keeps line breaks)
    from unipred_pddl import cli
    from unipred_pddl.api import record_env
    from unipred_pddl.cli.progress import console_display
    from unipred_pddl.errors import InputError
    from unipred_pddl.learning.pipeline import EmptyPoolError, run_pipeline
    from unipred_pddl.llm import ReplayMiss

    _check_llm_limits({"--llm-timeout": (llm_timeout, True), "--llm-max-calls": (llm_max_calls, False),
                       "--llm-max-tokens": (llm_max_tokens, False), "--llm-max-seconds": (llm_max_seconds, False)})
    given = {name: value for name, value in locals().items() if name in FLAG_PATHS and value is not None}
    cfg = resolve_config(config, set_ or [], given, encoder or [])
    if print_config:
        print(json.dumps(cfg.seeded().to_json(), indent=1, sort_keys=True))  # what config.json will hold
        return
    if out is None:
        raise _err("--out: the run folder is required (or --print-config to see the config)")
    if cfg.data.data is not None and not (Path(cfg.data.data) / "manifest.json").is_file():
        raise _err(f"{cfg.data.data}: not a dataset folder (no manifest.json)")
    try:
        from envs2d.oracle import demo_source
    except ModuleNotFoundError as e:
        raise _err(cli.missing_dependency(e), EXIT_FAILED) from None
    env = _env(cfg.data.domain)
    with console_display(cli.verbosity):
        try:
            run_pipeline(out, cfg, env.given_domain(), demo_source(env), allow_empty_pool=allow_empty_pool)
            record_env(out, env)  # how to build the env again, for eval/export from anywhere
        except EmptyPoolError as e:
            raise _err(f"{e}\n{_empty_pool_hint(out, cfg.proposer.name)}", EXIT_FAILED) from None
        except (InputError, ReplayMiss) as e:  # a replay miss: the options or data differ from the recording
            raise _err(str(e)) from None
        except ModuleNotFoundError as e:
            raise _err(cli.missing_dependency(e), EXIT_FAILED) from None
        except Exception as e:  # a bug, not bad input: exit 1 and say where the traceback is
            raise _internal(e, out / "log.txt") from None
    metrics = json.loads((out / "metrics.json").read_text())
    print(json.dumps({k: metrics[k] for k in ("classifier_trainings", "tau_predinv_s", "tau_predsel_s",
                                              "tau_skill_s", "selected_predicates", "unipred_version")
                      if k in metrics}))


def resolve_config(config_file: Path | None, sets: list[str], flags: dict[str, object],
                   encoders: list[str] | None = None) -> LearnConfig:
    """The run's ``LearnConfig``: the config file (TOML or JSON), then each ``--set KEY=VALUE``, then
    the named flags the user gave (``flags``: parameter name -> value, see ``FLAG_PATHS``; each
    ``--encoder TYPE=KIND`` of ``encoders`` sets ``invention.train.encoders.TYPE.kind``). The
    proposer ``auto`` (or none named anywhere) becomes ``llm`` when an endpoint is configured,
    else ``offline``. Bad input exits 2 with the file (or ``--set``) and the key path."""
    from unipred_pddl.learning.config import LearnConfig

    tree: dict[str, Any] = {}
    if config_file is not None:
        tree = _read_config_file(config_file)
        _build(LearnConfig, tree, str(config_file))
    for item in sets:
        key, eq, text = item.partition("=")
        if not eq or not key.strip():
            raise _err(f"--set {item}: expected KEY=VALUE, e.g. --set invention.train.epochs=50")
        _put(tree, key.strip(), _toml_value(text.strip()), f"--set {item}")
    if sets:
        _build(LearnConfig, tree, "--set")
    for name, value in flags.items():
        if name == "replay":
            _put(tree, "proposer.name", "replay", "--replay")
        _put(tree, FLAG_PATHS[name], str(value) if isinstance(value, Path) else value,
             "--" + name.replace("_", "-"))
    for item in encoders or []:
        type_name, eq, kind = (part.strip() for part in item.partition("="))
        if not eq or not type_name or not kind:
            raise _err(f"--encoder {item}: expected TYPE=KIND, e.g. --encoder contraption=pointnet")
        _put(tree, f"invention.train.encoders.{type_name}.kind", kind, f"--encoder {item}")
    prop = tree.get("proposer")
    if not isinstance(prop, dict) or prop.get("name", "auto") == "auto":
        from unipred_pddl.learning.proposers.llm import default_proposer

        endpoint = prop.get("endpoint") if isinstance(prop, dict) else None
        has_url = isinstance(endpoint, dict) and bool(endpoint.get("base_url"))
        _put(tree, "proposer.name", "llm" if has_url else default_proposer(), "--proposer")
    return _build(LearnConfig, tree, "command line" if flags or config_file is None else str(config_file))


def _read_config_file(path: Path) -> dict[str, Any]:
    """A TOML file (``.toml``) or a JSON one (anything else, e.g. ``config.json``) as a table."""
    import tomllib

    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise _err(f"{path}: cannot read the config file ({e})") from None
    try:
        doc = tomllib.loads(text) if path.suffix.lower() == ".toml" else json.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise _err(f"{path}: not valid TOML: {e}") from None
    except json.JSONDecodeError as e:
        raise _err(f"{path}:{e.lineno}:{e.colno}: not valid JSON: {e.msg}") from None
    if not isinstance(doc, dict):
        raise _err(f"{path}: expected a table of options at the top, got {type(doc).__name__}")
    return doc


def _toml_value(text: str) -> Any:
    """``VALUE`` of ``--set KEY=VALUE`` in TOML syntax (``50``, ``true``, ``[64, 64]``, ``"x"``); a
    bare word that is not TOML is taken as a string (``--set proposer.name=enumerate``)."""
    import tomllib

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _put(tree: dict[str, Any], path: str, value: Any, source: str) -> None:
    *parents, leaf = path.split(".")
    node = tree
    for i, part in enumerate(parents):
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise _err(f"{source}: {'.'.join(parents[:i + 1])} is an option, not a table of options")
        node = child
    node[leaf] = value


def _build(cls: type[C], tree: dict[str, Any], source: str) -> C:
    """``config_from_json`` with its ``ConfigError`` reported as ``SOURCE: key.path: message``."""
    import re

    from unipred_pddl.learning.config_io import ConfigError, config_from_json

    try:
        return config_from_json(cls, tree, cls.__name__)
    except ConfigError as e:
        # "LearnConfig.invention.train: unknown option epoch (known: ...)" -> "invention.train.epoch: unknown option
        # (known: ...)"; the root's name is left out of every path
        msg = re.sub(r"^(\S+): unknown option (\S+) \(", r"\1.\2: unknown option (", str(e))
        msg = re.sub(rf"^{cls.__name__}[.:]\s*", "", msg)
        raise _err(f"{source}: {msg}") from None


def _check_llm_limits(flags: dict[str, tuple[float | None, bool]]) -> None:
    """Each given LLM limit is a finite number, above zero where ``True`` (a timeout), else at least zero."""
    import math

    for flag, (value, positive) in flags.items():
        if value is not None and (not math.isfinite(value) or value < 0 or (positive and value == 0)):
            raise _err(f"{flag}: expected a {'positive' if positive else 'non-negative'} finite number, got {value}")


def _empty_pool_hint(out: Path, proposer: str) -> str:
    kept = (f" (the answers already received stay in {out / 'stages' / 'invention_partial' / 'llm_calls.jsonl'} "
            "and are not asked again)") if proposer == "llm" else ""
    return (f"No model was built. Rerun the same command to resume{kept}, or add --allow-empty-pool to build a "
            "model with the given predicates only.")


def eval_cmd(
    run: Annotated[Path, typer.Argument(help="run folder written by `unipred learn`")],
    split: Annotated[str, typer.Option(help="task distribution: train or test")] = "test",
    tasks: Annotated[int | None, typer.Option(
        help="number of sampled tasks (default 50; 30 per family with --family; 10 rollouts with --check-model)",
        show_default=False)] = None,
    seed: Annotated[int, typer.Option(help="task k uses seed (seed, 1000000 + k)")] = 0,
    planner: Annotated[str, typer.Option(
        help="task planner: builtin, or fd (Fast Downward; results in eval_<split>_fd.json/.md)")] = "builtin",
    domain: Annotated[str | None, typer.Option(help=_DOMAIN_OVERRIDE_HELP)] = None,
    family: Annotated[list[str] | None, typer.Option(
        help="a goal-shift task family of the environment (docs/evaluation.md), or all; repeatable. "
             "Learned and oracle success and side effects per family, eval_family_<name>.json")] = None,
    check_model: Annotated[bool, typer.Option(
        "--check-model", help="compare the learned operators with the oracle's on states of oracle rollouts "
                              "and perturbations of them: applicability precision and recall per controller, "
                              "given-predicate effects, effect consistency; writes eval_model_check.json")] = False,
) -> None:
    """Bilevel planning with the learned model on sampled tasks; writes eval_<split>.json and .md
    (eval_<split>_fd.json and .md with --planner fd). With --family, the goal-shift task families
    instead (eval_family_<name>.json); with --check-model, the model check against the oracle."""
    from rich.console import Console
    from rich.progress import Progress

    from unipred_pddl.errors import InputError
    from unipred_pddl.eval.learned import EvalConfig, evaluate_run, markdown_table
    from unipred_pddl.learning.bilevel import BilevelConfig

    if split not in ("train", "test"):
        raise _err(f"--split must be 'train' or 'test', got {split!r}")
    if planner not in ("builtin", "fd"):
        raise _err(f"--planner must be 'builtin' or 'fd', got {planner!r}")
    if not (run / "model" / "model.json").is_file():
        raise _err(f"{run}: no learned model (run `unipred learn --out {run}` first)")
    if tasks is not None and tasks < 1:
        raise _err(f"--tasks must be at least 1, got {tasks}")
    bilevel = BilevelConfig(planner="fd" if planner == "fd" else "builtin")
    try:
        env = _model_env(run, domain)
    except InputError as e:
        raise _err(str(e)) from None
    if family or check_model:
        _eval_extra(run, env, family or [], check_model, tasks, split, seed, bilevel)
        return
    tasks = 50 if tasks is None else tasks
    cfg = EvalConfig(split, tasks, seed, bilevel)
    with Progress(console=Console(stderr=True)) as bar:
        job = bar.add_task(f"eval {split}", total=tasks)
        try:
            res = evaluate_run(run, cfg, env, progress=lambda k, ok: bar.advance(job))
        except InputError as e:
            raise _err(str(e)) from None
        except Exception as e:
            raise _internal(e, run / "log.txt") from None
    print(markdown_table(res), end="")


def _eval_extra(run: Path, env: Env, families: list[str], check_model: bool, tasks: int | None, split: str,
                seed: int, bilevel: BilevelConfig) -> None:
    """``unipred eval --family`` / ``--check-model``: rich tables on the terminal, JSON in the run folder."""
    from rich.console import Console
    from rich.progress import Progress

    from unipred_pddl.errors import InputError
    from unipred_pddl.eval.families import (
        FAMILY_TASKS,
        evaluate_families_run,
        families_rich_table,
        select_families,
    )
    from unipred_pddl.eval.model_check import CHECK_TASKS, check_model_run, check_rich_tables

    console = Console()
    if not console.is_terminal:  # a log or a pipe: wide enough for every column
        console = Console(width=160)
    if families:
        try:
            chosen = select_families(env, families)
        except InputError as e:
            raise _err(str(e)) from None
        n = FAMILY_TASKS if tasks is None else tasks
        with Progress(console=Console(stderr=True)) as bar:
            jobs = {f.name: bar.add_task(f"family {f.name}", total=n) for f in chosen}
            try:
                results = evaluate_families_run(run, [f.name for f in chosen], n, split, seed, bilevel, env,
                                                progress=lambda name, k, ok: bar.advance(jobs[name]))
            except InputError as e:
                raise _err(str(e)) from None
            except Exception as e:
                raise _internal(e, run / "log.txt") from None
        console.print(families_rich_table(results))
    if check_model:
        try:
            res = check_model_run(run, CHECK_TASKS if tasks is None else tasks, seed, env)
        except InputError as e:
            raise _err(str(e)) from None
        except Exception as e:
            raise _internal(e, run / "log.txt") from None
        for table in check_rich_tables(res):
            console.print(table)


def export_cmd(
    run: Annotated[Path, typer.Argument(help="run folder written by `unipred learn`")],
    out: Annotated[Path, typer.Option(help="folder for domain.pddl and problems/")],
    tasks: Annotated[int, typer.Option(help="grounded problems to write from sampled tasks")] = 10,
    split: Annotated[str, typer.Option(help="task distribution of the problems")] = "test",
    seed: Annotated[int, typer.Option(help="task k uses seed (seed, 1000000 + k)")] = 0,
    domain: Annotated[str | None, typer.Option(help=_DOMAIN_OVERRIDE_HELP)] = None,
    inline_derived: Annotated[bool, typer.Option(
        "--inline-derived",
        help="compile the :derived axioms away (each derived atom replaced by its definition), for planners "
             "without axioms: unified-planning's PDDLReader, pyperplan; recursive axioms are an error")] = False,
) -> None:
    """Write the learned domain (predicates, :derived axioms, operators) and grounded problems."""
    import numpy as np

    from unipred_pddl.errors import InputError
    from unipred_pddl.eval.learned import EVAL_OFFSET
    from unipred_pddl.learning.model import LearnedModel
    from unipred_pddl.outputs import check_writable

    if not (run / "model" / "model.json").is_file():
        raise _err(f"{run}: no learned model (run `unipred learn --out {run}` first)")
    try:
        check_writable(out)
        env = _model_env(run, domain)
        model = LearnedModel.load(run / "model", env.classifiers())
        model.check_env(env)
    except (InputError, FileNotFoundError) as e:  # a truncated model folder is bad input too
        raise _err(str(e)) from None
    problems = []
    for k in range(tasks):
        t = env.sample_task(split, np.random.default_rng([seed, EVAL_OFFSET + k]))
        problems.append((f"{split}-{k:03d}-{t.name}", env.observe(t.init), t.goal))
    try:
        paths = model.export_pddl(out, problems, inline_derived=inline_derived)
    except InputError as e:  # recursive axioms with --inline-derived
        raise _err(str(e)) from None
    for p in paths:
        print(p)


def register(app: typer.Typer) -> None:
    app.command("learn")(learn_cmd)
    app.command("eval")(eval_cmd)
    app.command("export")(export_cmd)
