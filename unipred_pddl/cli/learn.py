"""``unipred learn``, ``unipred eval`` and ``unipred export``: the learning pipeline from the shell.

torch, numpy and the environments are imported inside the commands (start-up stays light).
Exit codes: 0 done, 1 failed (a stage raised, invention accepted no predicate), 2 bad input.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from unipred_pddl.errors import EXIT_BAD_INPUT, EXIT_FAILED

if TYPE_CHECKING:
    from envs2d import Env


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


def learn_cmd(
    domain: Annotated[str, typer.Option(help="environment name (see `unipred envs`) or module:Class")],
    out: Annotated[Path, typer.Option(help="run folder (created; a rerun resumes it)")],
    data: Annotated[Path | None, typer.Option(help="dataset folder; default: generate --demos oracle demos")] = None,
    demos: Annotated[int, typer.Option(help="oracle demonstrations to generate when --data is not given")] = 50,
    proposer: Annotated[str, typer.Option(
        help="enumerate | offline | llm | replay; auto: llm when UNIPRED_LLM_BASE_URL is set, else offline")] = "auto",
    seed: Annotated[int, typer.Option(help="seed of demos, classifier training, samplers")] = 0,
    derived_aware: Annotated[bool, typer.Option("--derived-aware/--no-derived-aware",
                                                help="derived-aware selection (off: the prior-work ablation)")] = True,
    sampler_epochs: Annotated[int, typer.Option(help="training epochs of each sampler")] = 250,
    no_completion: Annotated[bool, typer.Option("--no-completion", help="llm: skip PDDL completion")] = False,
    no_feedback: Annotated[bool, typer.Option("--no-feedback", help="llm: no scores in the prompts")] = False,
    single_shot: Annotated[bool, typer.Option("--single-shot", help="llm: one proposal round only")] = False,
    no_semantics: Annotated[bool, typer.Option("--no-semantics", help="llm: neutral names in prompts")] = False,
    llm_base_url: Annotated[str | None, typer.Option(help="OpenAI-compatible endpoint (llm proposer)")] = None,
    llm_model: Annotated[str | None, typer.Option(help="model name at that endpoint")] = None,
    llm_api_key_env: Annotated[str | None, typer.Option(help="environment variable holding the API key")] = None,
    llm_timeout: Annotated[float | None, typer.Option(
        help="seconds one HTTP try may take, connect to last byte (default 120)")] = None,
    llm_max_calls: Annotated[int | None, typer.Option(
        help="HTTP tries this run may make, retries included (default 200; 0: no limit)")] = None,
    llm_max_tokens: Annotated[int | None, typer.Option(
        help="tokens this run may spend, prompts and answers (default 2000000; 0: no limit)")] = None,
    llm_max_seconds: Annotated[float | None, typer.Option(
        help="seconds this run may spend waiting for the LLM, backoff included (default 1800; 0: no limit)")] = None,
    allow_empty_pool: Annotated[bool, typer.Option(
        "--allow-empty-pool", help="build a model even when invention accepted no predicate")] = False,
    replay: Annotated[Path | None, typer.Option(
        help="replay the LLM transcript of this run folder, no network (give the run's --domain, --demos, "
             "--seed and llm flags)")] = None,
) -> None:
    """Learn predicates, operators and samplers from demonstrations into a run folder."""
    from rich.console import Console

    from envs2d.oracle import demo_source
    from unipred_pddl.api import record_env
    from unipred_pddl.errors import InputError
    from unipred_pddl.learning.config import DataConfig, EndpointConfig, LearnConfig, ProposerConfig
    from unipred_pddl.learning.pipeline import EmptyPoolError, run_pipeline
    from unipred_pddl.learning.proposers.llm import LLMProposerConfig
    from unipred_pddl.learning.samplers import SamplerConfig
    from unipred_pddl.learning.selection import SelectionConfig
    from unipred_pddl.llm import ReplayMiss

    if data is not None and not (data / "manifest.json").is_file():
        raise _err(f"{data}: not a dataset folder (no manifest.json)")
    _check_llm_limits({"--llm-timeout": (llm_timeout, True), "--llm-max-calls": (llm_max_calls, False),
                       "--llm-max-tokens": (llm_max_tokens, False), "--llm-max-seconds": (llm_max_seconds, False)})
    env = _env(domain)
    if replay is not None:
        proposer = "replay"
    elif proposer == "auto":
        from unipred_pddl.learning.proposers.llm import default_proposer

        proposer = "llm" if llm_base_url else default_proposer()
    try:
        prop = ProposerConfig(
            name=proposer, transcript=str(replay) if replay is not None else None,
            llm=LLMProposerConfig(no_completion=no_completion, no_feedback=no_feedback, single_shot=single_shot,
                                  no_semantics=no_semantics),
            endpoint=EndpointConfig(base_url=llm_base_url, model=llm_model, api_key_env=llm_api_key_env,
                                    timeout_s=llm_timeout, max_calls=llm_max_calls, max_total_tokens=llm_max_tokens,
                                    max_seconds=llm_max_seconds))
        cfg = LearnConfig(seed=seed, data=DataConfig(domain=domain, data=str(data) if data else None, demos=demos),
                          proposer=prop, selection=SelectionConfig(derived_aware=derived_aware),
                          samplers=SamplerConfig(epochs=sampler_epochs))
    except InputError as e:
        raise _err(str(e)) from None
    console = Console(stderr=True)
    with console.status("starting") as status:
        def progress(stage: str, msg: str) -> None:
            status.update(f"[bold]{stage}[/bold]: {msg}")
            if not msg.startswith("step "):
                console.log(f"[bold]{stage}[/bold] {msg}")

        try:
            run_pipeline(out, cfg, env.given_domain(), demo_source(env), progress=progress,
                         allow_empty_pool=allow_empty_pool)
            record_env(out, env)  # how to build the env again, for eval/export from anywhere
        except EmptyPoolError as e:
            raise _err(f"{e}\n{_empty_pool_hint(out, proposer)}", EXIT_FAILED) from None
        except (InputError, ReplayMiss) as e:  # a replay miss: the options or data differ from the recording
            raise _err(str(e)) from None
        except ModuleNotFoundError as e:
            raise _err(f"{e} (a pipeline stage is not available in this installation)", 1) from None
        except Exception as e:  # a bug, not bad input: exit 1 and say where the traceback is
            raise _internal(e, out / "log.txt") from None
    metrics = json.loads((out / "metrics.json").read_text())
    console.log(f"selected: {', '.join(metrics.get('selected_predicates', []))}")
    print(json.dumps({k: metrics[k] for k in ("classifier_trainings", "tau_predinv_s", "tau_predsel_s",
                                              "tau_skill_s", "selected_predicates") if k in metrics}))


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
    tasks: Annotated[int, typer.Option(help="number of sampled tasks")] = 50,
    seed: Annotated[int, typer.Option(help="task k uses seed (seed, 1000000 + k)")] = 0,
    planner: Annotated[str, typer.Option(
        help="task planner: builtin, or fd (Fast Downward; results in eval_<split>_fd.json/.md)")] = "builtin",
    domain: Annotated[str | None, typer.Option(help=_DOMAIN_OVERRIDE_HELP)] = None,
) -> None:
    """Bilevel planning with the learned model on sampled tasks; writes eval_<split>.json and .md
    (eval_<split>_fd.json and .md with --planner fd)."""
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
    cfg = EvalConfig(split, tasks, seed, BilevelConfig(planner="fd" if planner == "fd" else "builtin"))
    try:
        env = _model_env(run, domain)
    except InputError as e:
        raise _err(str(e)) from None
    with Progress(console=Console(stderr=True)) as bar:
        job = bar.add_task(f"eval {split}", total=tasks)
        try:
            res = evaluate_run(run, cfg, env, progress=lambda k, ok: bar.advance(job))
        except InputError as e:
            raise _err(str(e)) from None
        except Exception as e:
            raise _internal(e, run / "log.txt") from None
    print(markdown_table(res), end="")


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
