"""`advgrasp-xsim dnn train|score`: train the PointNetGPD grasp classifier, or score a grasp with it (or a plug-in).

Torch is optional: both commands say how to install it when it is needed and missing (`score` with a user
classifier needs no torch).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import typer
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TaskID, TimeElapsedColumn

from advgrasp_xsim.commands import common, options
from advgrasp_xsim.dnn import require_torch
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.progress import make_progress

app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                  help="PointNetGPD grasp classifier: train it, or score grasps with it or your own classifier.")

#: Training grasp samplers (advgrasp_xsim.dnn.data.SAMPLERS, named here so the CLI need not import the data code).
SAMPLER_NAMES = ("suite", "antipodal")
#: Request-cost limits of a training run (each count multiplies the data build or the training time).
MAX_EPOCHS = 1000
MAX_RANDOM_OBJECTS = 1000  # pybullet_data's random_urdfs hold 1000 meshes
MAX_POOL = 10_000
MAX_PER_CLASS = 10_000
MAX_PER_FAMILY = 10_000
MAX_VIEWS = 16
MAX_THREADS = 256


def _weights_file(text: str) -> Path:
    """--weights: a readable file in torch's zip format, checked before torch is imported (seconds)."""
    p = options.check_input_file(str(text), "--weights")
    if not zipfile.is_zipfile(p):
        raise UserError(f"--weights {p}: not PointNetGPD weights written by `dnn train` (not a torch zip file)")
    return p


_weights_file.__name__ = "FILE"

#: The options `dnn score` and `dnn agreement` share.
ClassifierOpt = typer.Option("pointnetgpd", "--classifier",
                             help="pointnetgpd (shipped weights) or package.module:callable")
ScoreSeedOpt = options.seed_option("seed of the camera noise and the resampling")
WeightsOpt = typer.Option(None, "--weights", parser=_weights_file,
                          help="PointNetGPD weights from `dnn train` instead of the shipped ones")


@app.command("train")
def train(
    out: Path = options.out_file_option(..., "--out", help="weights file to write (.pt); the record goes next to "
                                        "it (.json)"),
    seed: int = options.seed_option("seed of the data (objects' grasps, camera, resampling, split) and training"),
    epochs: int = options.int_option(30, "--epochs", help="most passes (the cosine schedule's length; early "
                                     "stopping may end sooner)", ge=1, le=MAX_EPOCHS),
    random_objects: int = options.int_option(1000, "--random-objects", help="pybullet_data random meshes used "
                                             "(random/0 .. N-1)", ge=0, le=MAX_RANDOM_OBJECTS),
    per_family: int = options.int_option(40, "--per-family", help="procedural solids per family (box, cylinder, "
                                         "sphere, capsule, superquadric)", ge=0, le=MAX_PER_FAMILY),
    pool: int = options.int_option(100, "--pool", help="grasps sampled per object before balancing",
                                   ge=1, le=MAX_POOL),
    per_class: int = options.int_option(20, "--per-class", help="good and bad grasps kept per object (at most)",
                                        ge=1, le=MAX_PER_CLASS),
    views: int = options.int_option(2, "--views", help="jittered camera views rendered per grasp", ge=1,
                                    le=MAX_VIEWS),
    samples_per_epoch: int = options.int_option(0, "--samples-per-epoch", help="training grasps drawn per epoch "
                                                "(0: all)", ge=0, le=10_000_000),
    patience: int = options.int_option(3, "--patience", help="epochs without a better validation loss before "
                                       "stopping", ge=1, le=MAX_EPOCHS),
    max_minutes: float = options.float_option(60.0, "--max-minutes", help="wall-time budget of the training "
                                              "loop (0: none); no epoch starts that would pass it", ge=0.0),
    threads: int = options.int_option(1, "--threads", help="torch CPU threads (on a loaded machine one is "
                                      "faster: see docs/DNN.md)", ge=1, le=MAX_THREADS),
    workers: int = options.int_option(1, "--workers", help="processes building the data", ge=1, le=MAX_THREADS),
    sampler: str = options.choice_option("suite", "--sampler", choices=SAMPLER_NAMES, noun="sampler",
                                         help="training grasps: suite (Dex-Net + GraspNet) or antipodal"),
    data_cache: Path | None = options.out_dir_option(None, "--data-cache", help="folder caching each object's "
                                                     "rendered examples (reused for the same data settings)"),
    figures: Path | None = options.out_dir_option(None, "--figures", help="folder for the learning curves and "
                                                  "the reliability diagram (PNG)"),
    json: bool = common.JsonOpt,
) -> None:
    """Train PointNetGPD on analytic labels (objects disjoint from AdvGrasp-20); write weights and record."""
    if out.with_suffix(".json") == out:
        raise UserError(f"--out {out}: the weights file cannot end in .json (the training record goes there)")
    require_torch()
    from advgrasp_xsim.dnn.train import run_training

    console = common.console
    with make_progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                       TextColumn("{task.fields[info]}"), console=console, disable=json) as bar:
        tasks: dict[str, TaskID] = {}

        def on_object(i: int, n: int, source: str) -> None:
            if "data" not in tasks:
                tasks["data"] = bar.add_task("data: objects", total=n, info="")
            bar.update(tasks["data"], completed=i, info=source)

        def on_epoch(e: int, n: int, entry: dict) -> None:
            if "train" not in tasks:
                tasks["train"] = bar.add_task("train: epochs", total=n, info="")
            val = f", validation loss {entry['val_loss']:.4f}" if "val_loss" in entry else ""
            bar.update(tasks["train"], completed=e, info=f"loss {entry['train_loss']:.4f}{val}")

        record = run_training(out, seed=seed, epochs=epochs, n_random=random_objects, per_family=per_family,
                              pool=pool, per_class=per_class, views=views, threads=threads,
                              samples_per_epoch=samples_per_epoch, patience=patience, max_minutes=max_minutes,
                              workers=workers, data_progress=on_object, epoch_progress=on_epoch,
                              data_cache=data_cache, sampler=sampler, figures=figures)
    if json:
        common.print_json({k: record[k] for k in ("data_seed", "counts", "training", "curves", "temperature",
                                                    "train", "held_out", "seconds", "weights_sha256")})
        return
    ho = record["held_out"]

    def fmt(x: float | None) -> str:
        return "n/a" if x is None else f"{x:.3f}"

    typer.echo(f"wrote {out} and {out.with_suffix('.json')}\n"
               f"objects {record['split']['objects']}; grasps train {record['counts']['train']}, "
               f"test {record['counts']['test']}\n"
               f"test objects: accuracy {fmt(ho['accuracy'])}, balanced accuracy {fmt(ho['balanced_accuracy'])}, "
               f"ROC AUC {fmt(ho['roc_auc'])}, ECE {fmt(ho['ece'])} (temperature {record['temperature']:.3f}); "
               f"confusion (rows true bad/good, columns predicted bad/good) {ho['confusion_matrix']}")


@app.command("score")
def score(
    object: str = common.ObjectOpt,
    grasp: Path = options.input_file_option(..., "--grasp", help="two-finger grasp JSON file"),
    classifier: str = ClassifierOpt,
    seed: int = ScoreSeedOpt,
    weights: Path | None = WeightsOpt,
    mass: float | None = common.MassOpt,
    objects_dir: Path | None = common.ObjectsDirOpt,
    json: bool = common.JsonOpt,
) -> None:
    """The probability that a grasp is good, by PointNetGPD or your own classifier."""
    from advgrasp_xsim.dnn.api import SHIPPED, score_with

    if classifier != SHIPPED and weights is not None:
        raise UserError("--weights applies to --classifier pointnetgpd only")
    obj = common.object_from_options(object, mass, objects_dir)
    g = common.grasp_from_options(obj, grasp, "two_finger")  # refused like metrics/trial: closing the same way...
    if g.gripper != "two_finger":
        raise UserError(f"--grasp {grasp}: PointNetGPD scores two-finger grasps, this one is {g.gripper}")
    if classifier == SHIPPED:
        require_torch()  # only now: a bad object or grasp is refused without loading torch
    scores, counts = score_with(obj, [g], classifier, seed, weights)
    if json:
        common.print_json({"object": obj.name, "classifier": classifier, "seed": seed,
                           "probability_good": scores[0], "points_in_closing_region": counts[0]})
        return
    typer.echo(f"{obj.name}: P(good) = {scores[0]:.4f} by {classifier} "
               f"({counts[0]} camera points in the closing region, seed {seed})")


@app.command("agreement")
def agreement(
    suite: Path = options.input_file_option(Path("suites/advgrasp20.json"), "--suite", help="suite file whose "
                                            "original grasps and stored hold verdicts are compared"),
    classifier: str = ClassifierOpt,
    seed: int = ScoreSeedOpt,
    weights: Path | None = WeightsOpt,
    objects_dir: Path | None = common.ObjectsDirOpt,
    json: bool = common.JsonOpt,
) -> None:
    """The classifier's verdict on a suite's original two-finger grasps against each engine's stored hold trial."""
    from advgrasp_xsim.dnn.agreement import suite_agreement

    if classifier != "pointnetgpd" and weights is not None:
        raise UserError("--weights applies to --classifier pointnetgpd only")
    if classifier == "pointnetgpd":
        require_torch()
    result = suite_agreement(suite, objects_dir, classifier, seed, weights)
    if json:
        common.print_json(result)
        return
    typer.echo(f"{result['grasps']} two-finger grasps of {suite}; judged good by {classifier}: "
               f"{result['judged_good']}")
    for name, a in [*result["engines"].items(), ("label rule", result["label_rule"])]:
        agree = "n/a" if a["agreement"] is None else f"{a['agreement']:.3f}"
        typer.echo(f"  {name:10s} valid {a['valid']:4d}  agreement {agree}  confusion (rows reference bad/good, "
                   f"columns judged bad/good) {a['confusion_matrix']}")
