"""Scoring with an external nerfstudio: ``ns-train`` on the chosen views, ``ns-eval`` at the 40 evaluation views.

The paper's backbone is instant-NGP trained from scratch on the chosen views (PROTOCOL §5).
nerfstudio has it (``instant-ngp-bounded``, or ``splatfacto`` for 3DGS), but it pins old packages
(timm 0.6.7 among them), so it lives in an environment of its own, found through the commands
configured here (``ns_train``, ``ns_eval``: names on ``PATH`` or paths). Set-up and use:
docs/avs.md, "Scoring with nerfstudio".

For each view set, ``NerfstudioBackbone.fit``:

1. writes one dataset folder (``pun_lightning.avs.export``): the chosen views and the evaluation views
   as RGBA PNGs, and one ``transforms.json`` whose ``train_filenames`` are the chosen views and whose
   ``val_filenames`` and ``test_filenames`` are the evaluation views (nerfstudio's dataparser then
   takes the splits from the file instead of its own eval mode);
2. runs ``<ns_train> <method> --data <folder> --output-dir <run> --experiment-name pun --timestamp run
   --max-num-iterations <iterations_per_view × views> --vis tensorboard
   --viewer.quit-on-train-completion True <extra_args> <dataparser> <dataparser_args>``;
3. runs ``<ns_eval> --load-config <run>/pun/<method>/run/config.yml --output-path <run>/eval.json``
   and reads ``results`` back: ``psnr`` (nerfstudio's mean of per-image PSNR, this project's
   ``psnr``), ``ssim`` and ``lpips`` (torchmetrics' LPIPS, AlexNet by default: the ``lpips_alex``
   column).

MSE and the mesh metrics (Acc, Comp, CR) are not in ns-eval's output and stay empty for this
backbone; coverage (Vis, Vis. A.) depends only on the views and is computed as for every backbone.
A command that fails raises ``NerfstudioError`` naming the command, its exit status and its log.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from pun_lightning.avs.export import export_nerf_dataset
from pun_lightning.views import Views

#: ns-eval's result names → this project's table columns.
NS_EVAL_COLUMNS = {"psnr": "psnr", "ssim": "ssim", "lpips": "lpips_alex"}


class NerfstudioError(RuntimeError):
    """An external nerfstudio command failed or wrote nothing readable."""


@dataclasses.dataclass(frozen=True)
class NerfstudioConfig:
    """Settings of the nerfstudio backbone (the ``nerfstudio`` key of evaluate configs).

    Attributes:
        ns_train: the ``ns-train`` command of nerfstudio's environment (a name on ``PATH`` or a path).
        ns_eval: its ``ns-eval`` command.
        method: the nerfstudio method: ``instant-ngp-bounded`` (the paper's NeRF), ``splatfacto`` (3DGS), ...
        iterations_per_view: training iterations per chosen view (the paper: 2,000 a view), so
            ``--max-num-iterations`` is this times the number of views.
        extra_args: more ``ns-train`` arguments before the dataparser (a white background by default,
            as the data is rendered on white).
        dataparser: the dataparser subcommand; ``nerfstudio-data`` reads the split lists of transforms.json.
        dataparser_args: its arguments. By default the poses are taken as they are (no re-orienting,
            re-centring or re-scaling): the object is centred at the origin with bounding-box diagonal
            ``objects.scale`` (2), inside nerfstudio's default scene box of half-side 1.
        workdir: where the datasets and runs go (one folder per fit, kept); None: a temporary folder
            per fit, removed afterwards.
        timeout_s: seconds each command may run (None: no limit).
    """

    ns_train: str = "ns-train"
    ns_eval: str = "ns-eval"
    method: str = "instant-ngp-bounded"
    iterations_per_view: int = 2000
    extra_args: tuple[str, ...] = ("--pipeline.model.background-color", "white")
    dataparser: str = "nerfstudio-data"
    dataparser_args: tuple[str, ...] = ("--orientation-method", "none", "--center-method", "none",
                                        "--auto-scale-poses", "False")  # fmt: skip
    workdir: str | None = None
    timeout_s: float | None = None

    def __post_init__(self) -> None:
        if self.iterations_per_view < 1:
            raise ValueError(f"nerfstudio: iterations_per_view must be positive, got {self.iterations_per_view}")
        object.__setattr__(self, "extra_args", tuple(str(arg) for arg in self.extra_args))
        object.__setattr__(self, "dataparser_args", tuple(str(arg) for arg in self.dataparser_args))

    def executable(self, key: str) -> str:
        """The resolved path of ``ns_train`` or ``ns_eval``; a clear error when it is not found."""
        command = getattr(self, key)
        found = shutil.which(command)
        if found is None:
            raise FileNotFoundError(
                f"nerfstudio.{key}: {command!r} is not an executable on PATH or a path; install nerfstudio in its "
                "own environment and point this key at its command (docs/avs.md, 'Scoring with nerfstudio')"
            )
        return found


@dataclasses.dataclass
class NerfstudioReconstruction:
    """A finished nerfstudio run: its folder and ns-eval's scores at the evaluation views.

    It has no ``render``: nerfstudio renders the evaluation views itself, in ns-eval, and ``Scorer``
    takes ``image_scores`` from any reconstruction that has them."""

    folder: Path
    results: dict[str, float]

    def image_scores(self) -> dict[str, float]:
        """The table's image columns from ns-eval (``NS_EVAL_COLUMNS``)."""
        return {column: float(self.results[name]) for name, column in NS_EVAL_COLUMNS.items() if name in self.results}

    def points(self) -> np.ndarray:
        return np.zeros((0, 3), np.float32)  # no surface from ns-eval: the mesh metrics stay empty


class NerfstudioBackbone:
    """Train and evaluate with an external nerfstudio (see the module docstring).

    ``Scorer`` gives it the evaluation views (``needs_eval_views``): ns-eval scores the run itself.
    """

    name = "nerfstudio"
    needs_eval_views = True
    scores_itself = True

    def __init__(self, config: NerfstudioConfig | None = None):
        self.config = config or NerfstudioConfig()
        self.train_command = self.config.executable("ns_train")
        self.eval_command = self.config.executable("ns_eval")

    def fit(self, views: Views, eval_views: Views | None = None) -> NerfstudioReconstruction:
        if eval_views is None:
            raise ValueError("nerfstudio: fit needs the evaluation views (ns-eval scores the run on them)")
        config = self.config
        if config.workdir is None:
            with tempfile.TemporaryDirectory(prefix="pun-nerfstudio-") as folder:
                return self._run(Path(folder), views, eval_views)
        root = Path(config.workdir)
        root.mkdir(parents=True, exist_ok=True)
        return self._run(Path(tempfile.mkdtemp(prefix=f"{len(views):02d}views-", dir=root)), views, eval_views)

    def _run(self, folder: Path, views: Views, eval_views: Views) -> NerfstudioReconstruction:
        config = self.config
        data = folder / "data"
        write_split_dataset(data, views, eval_views)
        run = folder / "run"
        train = [self.train_command, config.method, "--data", str(data), "--output-dir", str(run),
                 "--experiment-name", "pun", "--timestamp", "run",
                 "--max-num-iterations", str(config.iterations_per_view * len(views)),
                 "--vis", "tensorboard", "--viewer.quit-on-train-completion", "True", *config.extra_args,
                 config.dataparser, *config.dataparser_args]  # fmt: skip
        self._call(train, folder / "ns-train.log")
        trained = run / "pun" / config.method / "run" / "config.yml"
        if not trained.is_file():
            raise NerfstudioError(f"ns-train finished but wrote no {trained} (log: {folder / 'ns-train.log'})")
        metrics = folder / "eval.json"
        self._call([self.eval_command, "--load-config", str(trained), "--output-path", str(metrics)],
                   folder / "ns-eval.log")  # fmt: skip
        try:
            results = json.loads(metrics.read_text())["results"]
        except (OSError, ValueError, KeyError, TypeError) as error:
            raise NerfstudioError(f"ns-eval wrote no readable results to {metrics}: {error}") from error
        if "psnr" not in results:
            raise NerfstudioError(f"{metrics}: ns-eval's results have no psnr; keys: {sorted(results)}")
        return NerfstudioReconstruction(folder, {key: float(value) for key, value in results.items()
                                                 if isinstance(value, int | float)})  # fmt: skip

    def _call(self, command: list[str], log: Path) -> None:
        with open(log, "w") as handle:
            try:
                status = subprocess.run(command, stdout=handle, stderr=subprocess.STDOUT,
                                        timeout=self.config.timeout_s).returncode  # fmt: skip
            except subprocess.TimeoutExpired as error:
                raise NerfstudioError(f"{Path(command[0]).name} ran past timeout_s={self.config.timeout_s} "
                                      f"(log: {log})") from error  # fmt: skip
        if status != 0:
            tail = log.read_text().strip().splitlines()[-5:]
            raise NerfstudioError(f"{Path(command[0]).name} exited with status {status} (log: {log}): "
                                  + " / ".join(tail))  # fmt: skip


def write_split_dataset(folder: Path, views: Views, eval_views: Views) -> Path:
    """One nerfstudio dataset of the chosen views (train) and the evaluation views (val and test)."""
    export_nerf_dataset(folder, views, eval_views)
    meta = json.loads((folder / "transforms.json").read_text())
    evaluation = json.loads((folder / "eval" / "transforms.json").read_text())
    # Each frame carries its camera (nerfstudio reads per-frame intrinsics first): the evaluation views
    # may have another resolution than the chosen ones.
    for source in (meta, evaluation):
        camera = {key: source[key] for key in ("fl_x", "fl_y", "cx", "cy", "w", "h")}
        for frame in source["frames"]:
            frame.update(camera)
    for frame in evaluation["frames"]:
        frame["file_path"] = f"eval/{frame['file_path']}"
    train = [frame["file_path"] for frame in meta["frames"]]
    test = [frame["file_path"] for frame in evaluation["frames"]]
    meta["frames"] = meta["frames"] + evaluation["frames"]
    meta.update(train_filenames=train, val_filenames=test, test_filenames=test)
    path = folder / "transforms.json"
    path.write_text(json.dumps(meta, indent=2))
    return path
