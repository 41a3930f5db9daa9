"""``python -m pun_lightning select|evaluate``: choose views for one object, or run the AVS benchmark.

    python -m pun_lightning select --ckpt runs/quickstart/**/last.ckpt \\
        --object data/banks/quickstart-val/mug__proc-0003 --num-views 20 --export runs/select/mug
    python -m pun_lightning evaluate --config configs/avs/quickstart.yaml

``--object`` is a view bank folder (``python -m data_gen bank``) or a mesh file (rendered on
demand with Blender, with the render settings of the checkpoint's dataset when its manifest is
found, else ``--render.*``). ``select`` writes the selection log (``--log``, default
``<export or runs/select>/<object>__<method>__s<seed>.json``) and, with ``--export``, a NeRF /
nerfstudio dataset folder of the chosen views plus the 40 evaluation views.
"""

from __future__ import annotations

import dataclasses
import sys
import typing
from collections.abc import Sequence
from pathlib import Path

from jsonargparse import ActionConfigFile, ArgumentParser

from data_gen.settings import RenderSettings
from pun_lightning.app.blender_environment import open_environment
from pun_lightning.app.config_files import check_command_line
from pun_lightning.app.evaluate import EvaluateConfig, SelectionSettings, evaluate
from pun_lightning.app.parts import dataset_config, mesh_object_scale, selection_parts
from pun_lightning.avs.backbones import backbone_names, get_backbone, make_backbone
from pun_lightning.avs.export import export_files, export_nerf_dataset
from pun_lightning.avs.methods import describe_methods, parse_method
from pun_lightning.avs.rollout import ScoredSelection, log_name, select_and_score
from pun_lightning.avs.scoring import Scorer
from pun_lightning.formats.banks import is_bank
from pun_lightning.settings import ConfigFileError


@dataclasses.dataclass(frozen=True, kw_only=True)
class SelectConfig(SelectionSettings):
    """One object's selection (``select``); the selection settings are evaluate's (``SelectionSettings``).

    Attributes:
        object: a view bank folder or a mesh file.
        method: the method (``--help`` lists them); PUN variants as ``pun:small+all@0.1``.
        seed: the selection seed (candidates and first view).
        log: where to write the selection log (default: beside the export, else ``runs/select``).
        export: write a NeRF / nerfstudio dataset of the chosen views and the evaluation views here.
        score: print coverage and reconstruction scores of the chosen views.
    """

    object: str
    method: str = "pun"
    seed: int = 0
    log: str | None = None
    export: str | None = None
    score: bool = True


def _field_help(cls: type) -> dict[str, str]:
    """Each field's line of the ``Attributes:`` sections of ``cls`` and its bases (the ``--help`` texts)."""
    import docstring_parser

    helps: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        for param in docstring_parser.parse(klass.__doc__ or "").params:
            helps[param.arg_name] = " ".join((param.description or "").split())
    return helps


def _add_fields(parser: ArgumentParser, cls: type, extra_help: dict[str, str]) -> None:
    """The options of a settings dataclass: ``--num-views`` and ``--num_views`` for each field, a group
    for a nested dataclass (``--radiance_field.iterations``), the types and defaults the class declares."""
    hints, helps = typing.get_type_hints(cls), {**_field_help(cls), **extra_help}
    for field in dataclasses.fields(cls):
        kind = hints[field.name]
        if dataclasses.is_dataclass(kind):
            parser.add_class_arguments(kind, field.name, as_group=True)
            continue
        names = [f"--{field.name.replace('_', '-')}"] + ([f"--{field.name}"] if "_" in field.name else [])
        default = field.default_factory() if field.default_factory is not dataclasses.MISSING else field.default
        required = default is dataclasses.MISSING
        parser.add_argument(*names, dest=field.name, type=kind, required=required,
                            default=None if required else default, help=helps.get(field.name, ""))  # fmt: skip


def _parser() -> ArgumentParser:
    parser = ArgumentParser(prog="python -m pun_lightning", description=__doc__.splitlines()[0])
    commands = parser.add_subcommands(dest="command")

    choose = ArgumentParser(description="Select views of one object and write the selection log.")
    methods = "; ".join(describe_methods().splitlines())
    _add_fields(choose, SelectConfig, {"method": f"one of: {methods}. PUN variants as pun:small+all@0.1",
                                       "backbone": f"the reconstruction --score uses: one of "
                                                   f"{', '.join(backbone_names())}"})  # fmt: skip
    commands.add_subcommand("select", choose, help="choose views for one object")

    bench = ArgumentParser(description="Methods × objects × seeds → logs, scores, tables and a figure.")
    bench.add_argument("--config", action=ActionConfigFile, help="an evaluation config (configs/avs/*.yaml)")
    bench.add_class_arguments(EvaluateConfig, as_positional=False)
    commands.add_subcommand("evaluate", bench, help="run the active-view-selection benchmark")
    return parser


def _render_settings(data_hparams: dict, overrides: dict):
    """Render settings of the model's dataset (its manifest, when found), updated with ``overrides``."""
    return RenderSettings(**{**dataset_config(data_hparams).get("render", {}), **overrides})


def select_command(options: SelectConfig) -> ScoredSelection:
    """Select (and score) views of one object as ``select`` does; returns the run."""
    parse_method(options.method)
    if options.export:
        export_files(Path(options.export))  # a folder that is not an earlier export is refused before selecting
    target = Path(options.object)
    if not is_bank(target) and not target.is_file():
        raise SystemExit(f"select: --object {target} is neither a view bank folder nor a mesh file")
    parts = selection_parts([options.method], options.ckpt, radiance_field=options.radiance_field,
                            fuse_cpu=options.fuse_cpu, data=not is_bank(target))  # fmt: skip
    if is_bank(target):
        env = open_environment(target, options.sampler)
    else:
        data = parts.data_hparams  # a mesh file is rendered as the model's data was
        env = open_environment(target, options.sampler, render=_render_settings(data, options.render),
                               object_scale=mesh_object_scale(data, options.object_scale))  # fmt: skip
    try:
        parts = parts.at_scale(env.object_scale)  # the object's scale sizes the retrained field's box
        scorer = None
        if options.score:  # the backbone's settings are the key its entry names (radiance_field), if any
            settings = getattr(options, get_backbone(options.backbone).key, None)
            backbone = make_backbone(options.backbone, settings, env.object_scale)
            scorer = Scorer(env.eval_views(), *env.mesh(), backbone=backbone)
        run = select_and_score(env, scorer, options.method, parts, options.num_views, options.seed,
                               options.num_candidates, [options.num_views], progress=not is_bank(target),
                               distinct=options.distinct_views)  # fmt: skip
        log, views = run.log, run.views
        folder = Path(options.export) if options.export else Path("runs/select")
        path = log.save(options.log or folder / log_name(env.name, options.method, options.seed))
        print(f"{env.name}: {len(views)} views with {options.method} in {log.timings['total_s']:.2f} s "
              f"(select {log.timings['select_s']:.3f} s, render {log.timings['render_s']:.3f} s, inference "
              f"{log.timings['inference_s']:.3f} s, retrain {log.timings['retrain_s']:.3f} s; {log.fallbacks} "
              f"filter fallbacks) → {path}")  # fmt: skip
        if options.export:
            extra = {"method": options.method, "seed": options.seed, "object": env.name}
            transforms = export_nerf_dataset(options.export, views, env.eval_views(), extra)
            print(f"NeRF dataset: {transforms}")
        if options.score:
            scores = run.scores[max(run.scores)]
            print("scores: " + ", ".join(f"{name} {value:.4g}" for name, value in scores.items()))
    finally:
        env.close()
    return run


def _config(cls: type, options):
    """A parsed subcommand's options as its settings dataclass (``SelectConfig``, ``EvaluateConfig``)."""
    data = options.as_dict()
    return cls(**{field.name: data[field.name] for field in dataclasses.fields(cls)})


def select_config(args: Sequence[str]) -> SelectConfig:
    """``select``'s settings from its command line (``args`` after ``select``)."""
    return _config(SelectConfig, _parser().parse_args(["select", *args])["select"])


def main(args: Sequence[str] | None = None) -> int:
    parser = _parser()
    argv = list(sys.argv[1:] if args is None else args)
    try:
        check_command_line(argv)
    except ConfigFileError as error:
        raise SystemExit(f"{next(iter(argv), 'evaluate')}: {error}") from None
    namespace = parser.parse_args(list(args) if args is not None else None)
    options = namespace[namespace.command]
    if namespace.command == "select":
        from data_gen.objects.sources import ObjectLoadError

        try:
            select_command(_config(SelectConfig, options))
            return 0
        except (ValueError, FileNotFoundError, ObjectLoadError) as error:  # bad input (a broken mesh): one line
            raise SystemExit(f"select: {error}") from error
    try:
        config = _config(EvaluateConfig, options)
        result = evaluate(config)
    except (ValueError, FileNotFoundError) as error:  # bad input (a checkpoint, a bank, a training object)
        message = str(error)  # some refusals name the command already
        raise SystemExit(message if message.startswith("evaluate: ") else f"evaluate: {message}") from error
    files = "{scores.csv,table.csv,table.md,wins.md,timing.md,metric_vs_views.png,logs/}"
    if config.suites is not None:
        print((Path(config.out_dir) / "protocol.md").read_text())
        print(f"written: {config.out_dir}/protocol.md and {config.out_dir}/{{{','.join(config.suites)}}}/{files}")
    else:
        print((Path(config.out_dir) / "table.md").read_text())
        print(f"written: {config.out_dir}/{files}")
    if result["failures"]:
        print(f"evaluate: {len(result['failures'])} objects failed (failures.json); the table has the others",
              file=sys.stderr)  # fmt: skip
    return 0 if result["rows"] and not result["failures"] else 1


if __name__ == "__main__":
    sys.exit(main())
