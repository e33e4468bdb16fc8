"""``unipred pretrain-encoder``: rebuild the built-in frozen image encoder from unlabeled crops.

The shipped weights (``unipred_pddl/learning/weights/image_encoder.pt`` and its ``.json``) are what
this command writes with its defaults; on one CPU thread it takes 5 to 10 minutes and gives the
same weights for the same seed. torch and the environments are imported inside the command.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from unipred_pddl.errors import EXIT_BAD_INPUT

DEFAULT_ENVS = "packing"
DEFAULT_SAMPLES = 4000
DEFAULT_EPOCHS = 20
DEFAULT_SEED = 0


def pretrain(envs: list[str], samples: int, epochs: int, seed: int,
             progress: Any = None) -> tuple[Any, dict[str, Any]]:
    """Collect ``samples`` train-split crops of ``envs`` and pretrain the encoder on them; the frozen
    encoder and the record its JSON keeps (the command line and the tests use this one function)."""
    from dataclasses import asdict

    from envs2d.crops import collect_crops
    from unipred_pddl.learning.image_encoder import ImageEncoderSpec, PretrainConfig, pretrain_encoder

    spec = ImageEncoderSpec()
    cfg = PretrainConfig(epochs=epochs, seed=seed)
    t0 = time.perf_counter()
    crops = collect_crops(envs, samples, seed=seed, split="train", size=spec.size)
    t_data = time.perf_counter() - t0
    enc, info = pretrain_encoder(crops, spec, cfg, progress)
    record = {"objective": "spatial-keypoint autoencoder: MLP decoder reconstructs the half-resolution crop "
                           "(pixel + gradient-difference squared error)",
              "data": {"envs": list(envs), "split": "train", "samples": samples, "seed": seed,
                       "source": "observed crops of sampled initial states and of random controller executions"},
              "pretrain": asdict(cfg), "command": command_line(envs, samples, epochs, seed),
              "data_seconds": round(t_data, 1), **info}
    return enc, record


def command_line(envs: list[str], samples: int, epochs: int, seed: int) -> str:
    return (f"unipred pretrain-encoder --out FILE --envs {','.join(envs)} --samples {samples} --epochs {epochs} "
            f"--seed {seed}")


def pretrain_cmd(
    out: Annotated[Path, typer.Option(help="weights file to write (a .pt state dict; its .json beside it)")],
    envs: Annotated[str, typer.Option(
        help="comma-separated environments whose observed crops are the training data (train split only)")
    ] = DEFAULT_ENVS,
    samples: Annotated[int, typer.Option(help="distinct crops to train on")] = DEFAULT_SAMPLES,
    epochs: Annotated[int, typer.Option(help="passes over the crops")] = DEFAULT_EPOCHS,
    seed: Annotated[int, typer.Option(help="seed of the data, the initial weights and the minibatch order")
    ] = DEFAULT_SEED,
) -> None:
    """Pretrain the built-in image encoder self-supervised (no labels) on unlabeled object crops.

    The defaults rebuild the shipped weights (unipred_pddl/learning/weights/image_encoder.pt); use another file
    with `unipred learn --image-encoder builtin:FILE`."""
    from envs2d import UnknownEnvError
    from unipred_pddl.learning.image_encoder import save_encoder

    names = [e.strip() for e in envs.split(",") if e.strip()]
    if not names:
        print("error: --envs: name at least one environment", file=sys.stderr)
        raise typer.Exit(EXIT_BAD_INPUT)
    if samples < 1 or epochs < 1:
        print("error: --samples and --epochs must be at least 1", file=sys.stderr)
        raise typer.Exit(EXIT_BAD_INPUT)
    if out.suffix != ".pt":
        print(f"error: --out {out}: expected a .pt file (its .json is written beside it)", file=sys.stderr)
        raise typer.Exit(EXIT_BAD_INPUT)

    def say(epoch: int, loss: float) -> None:
        print(f"epoch {epoch}/{epochs}: loss {loss:.5f}", file=sys.stderr)

    try:
        enc, record = pretrain(names, samples, epochs, seed, say)
    except UnknownEnvError as e:
        print(f"error: {e}", file=sys.stderr)
        raise typer.Exit(EXIT_BAD_INPUT) from None
    except ValueError as e:  # an environment without crops
        print(f"error: {e}", file=sys.stderr)
        raise typer.Exit(EXIT_BAD_INPUT) from None
    path = save_encoder(out, enc, record)
    print(json.dumps({"weights": str(path), "json": str(path.with_suffix(".json")), "crops": record["crops"],
                      "seconds": record["seconds"], "final_loss": record["losses"][-1],
                      "data_sha256": record["data_sha256"]}))


def register(app: typer.Typer) -> None:
    app.command("pretrain-encoder")(pretrain_cmd)
