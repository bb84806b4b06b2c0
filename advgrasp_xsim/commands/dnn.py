"""`advgrasp-xsim dnn train|score`: train the PointNetGPD grasp classifier, or score a grasp with it (or a plug-in).

Torch is optional: both commands say how to install it when it is needed and missing (`score` with a user
classifier needs no torch).
"""

from __future__ import annotations

from pathlib import Path

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from advgrasp_xsim.commands import common
from advgrasp_xsim.dnn import require_torch
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import Grasp, load_json_model

app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                  help="PointNetGPD grasp classifier: train it, or score grasps with it or your own classifier.")


def _positive(value: int, flag: str, minimum: int = 1) -> None:
    if value < minimum:
        raise UserError(f"{flag} must be at least {minimum}, got {value}")


@app.command("train")
def train(
    out: Path = typer.Option(..., "--out", help="weights file to write (.pt); the record goes next to it (.json)"),
    seed: int = typer.Option(0, "--seed", help="seed of the data (objects' grasps, camera, resampling) and training"),
    epochs: int = typer.Option(8, "--epochs", help="passes over the training examples"),
    random_objects: int = typer.Option(48, "--random-objects", help="pybullet_data random meshes used (0..999)"),
    pool: int = typer.Option(100, "--pool", help="grasps sampled per object before balancing"),
    per_class: int = typer.Option(20, "--per-class", help="good and bad examples kept per object (at most)"),
    threads: int = typer.Option(1, "--threads", help="torch CPU threads"),
    sampler: str = typer.Option("suite", "--sampler", help="training grasps: suite (Dex-Net + GraspNet) or antipodal"),
    data_cache: Path | None = typer.Option(None, "--data-cache", help="reuse or store the examples (.npz)"),
    json: bool = common.JsonOpt,
) -> None:
    """Train PointNetGPD on analytic labels (objects disjoint from AdvGrasp-20); write weights and record."""
    require_torch()
    _positive(epochs, "--epochs")
    _positive(pool, "--pool")
    _positive(per_class, "--per-class")
    _positive(threads, "--threads")
    if not 0 <= random_objects <= 1000:
        raise UserError(f"--random-objects must be in 0..1000, got {random_objects}")
    from advgrasp_xsim.dnn.train import run_training

    console = common.console
    live = console.is_terminal and not json
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TextColumn("{task.fields[info]}"), console=console, disable=not live) as bar:
        tasks: dict[str, int] = {}

        def on_object(i: int, n: int, source: str) -> None:
            if live:
                if "data" not in tasks:
                    tasks["data"] = bar.add_task("data", total=n, info="")
                bar.update(tasks["data"], completed=i, info=source)
            elif i < n:
                typer.echo(f"data: object {i + 1}/{n} {source}", err=True)

        def on_epoch(e: int, n: int, loss: float) -> None:
            if live:
                if "train" not in tasks:
                    tasks["train"] = bar.add_task("train", total=n, info="")
                bar.update(tasks["train"], completed=e, info=f"loss {loss:.4f}")
            else:
                typer.echo(f"train: epoch {e}/{n} loss {loss:.4f}", err=True)

        record = run_training(out, seed=seed, epochs=epochs, n_random=random_objects, pool=pool,
                              per_class=per_class, threads=threads, data_progress=on_object, epoch_progress=on_epoch,
                              data_cache=data_cache, sampler=sampler)
    if json:
        common.print_json({k: record[k] for k in ("data_seed", "counts", "loss_per_epoch", "train", "held_out",
                                                    "seconds", "weights_sha256")})
        return
    ho = record["held_out"]
    cm = ho["confusion_matrix"]
    acc = "n/a" if ho["accuracy"] is None else f"{ho['accuracy']:.3f}"
    typer.echo(f"wrote {out} and {out.with_suffix('.json')}\n"
               f"train {record['counts']['train']}, held out {record['counts']['held_out']}\n"
               f"held-out accuracy {acc}; confusion (rows true bad/good, columns predicted bad/good) {cm}")


@app.command("score")
def score(
    object: str = common.ObjectOpt,  # noqa: A002 - the CLI flag is --object
    grasp: Path = typer.Option(..., "--grasp", help="two-finger grasp JSON file"),
    classifier: str = typer.Option("pointnetgpd", "--classifier",
                                   help="pointnetgpd (shipped weights) or package.module:callable"),
    seed: int = typer.Option(0, "--seed", help="seed of the camera noise and the resampling"),
    weights: Path | None = typer.Option(None, "--weights",
                                        help="PointNetGPD weights from `dnn train` instead of the shipped ones"),
    mass: float | None = common.MassOpt,
    objects_dir: Path | None = common.ObjectsDirOpt,
    json: bool = common.JsonOpt,
) -> None:
    """The probability that a grasp is good, by PointNetGPD or your own classifier."""
    from advgrasp_xsim.dnn.api import SHIPPED, score_with

    if classifier == SHIPPED:
        require_torch()
    elif weights is not None:
        raise UserError("--weights applies to --classifier pointnetgpd only")
    g = load_json_model(Grasp, grasp)
    obj = common.object_from_options(object, mass, objects_dir)
    scores, counts = score_with(obj, [g], classifier, seed, weights)
    if json:
        common.print_json({"object": obj.name, "classifier": classifier, "seed": seed,
                           "probability_good": scores[0], "points_in_closing_region": counts[0]})
        return
    typer.echo(f"{obj.name}: P(good) = {scores[0]:.4f} by {classifier} "
               f"({counts[0]} camera points in the closing region, seed {seed})")
