"""The objects a run scores: view banks (rendered first where a bank config is given) or mesh files,
opened one at a time; one that cannot be opened is recorded and the run goes on."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from data_gen.bank import bank_config_from_yaml, make_banks
from data_gen.objects.sources import ObjectLoadError
from pun_lightning.app.evaluate.config import EvaluateConfig
from pun_lightning.app.evaluate.tasks import open_object
from pun_lightning.formats.banks import BankError, across_categories, find_banks, find_incomplete_banks


def prepare_banks(config: EvaluateConfig, failures: list[dict[str, str]], progress: bool = True) -> None:
    """Render the view banks of ``bank_config`` into ``banks`` that are missing (objects that fail are
    appended to ``failures``); nothing without a ``bank_config``.

    Every run, not only when the folder is missing: make_banks keeps the complete banks made with these
    settings and renders the missing ones, so an interrupted bank run is completed (it used to be taken
    as done, and evaluate scored the banks that happened to exist)."""
    if config.banks is None or config.bank_config is None:
        return
    bank_config = bank_config_from_yaml(config.bank_config, out_dir=config.banks)
    if config.holdout_views is not None:  # the grid evaluate scores is the one the banks render
        bank_config = dataclasses.replace(bank_config, holdout_views=config.holdout_views)
    if config.max_objects is not None:  # render only what is used
        limits = [n for n in (bank_config.max_objects, config.max_objects) if n is not None]
        bank_config = dataclasses.replace(bank_config, max_objects=min(limits))
    index = make_banks(bank_config, progress=progress)
    failures.extend({"object": failure["object"], "reason": f"bank: {failure['reason']}"}
                    for failure in index["failures"])  # fmt: skip


def environments(config: EvaluateConfig, failures: list[dict[str, str]], object_scale: float,
                  progress: bool = True):  # fmt: skip
    """Each object's path and environment, opened in turn (mesh files scaled to ``object_scale``); one that
    cannot be opened (a broken bank or mesh) is appended to ``failures`` with the reason, and the run goes
    on with the next."""
    if config.banks is not None:
        root = Path(config.banks)
        prepare_banks(config, failures, progress)
        if config.bank_config is None:  # with one, the bank run has named them already
            for path, reason in find_incomplete_banks(root).items():  # they were left out silently, exit 0
                print(f"{path}: skipped ({reason})", flush=True)
                failures.append({"object": str(path), "reason": reason})
        banks = {path.name: path for path in find_banks(root)}
        targets = [banks[name] for name in across_categories(list(banks))][: config.max_objects]
    else:
        targets = [Path(path) for path in config.objects[: config.max_objects]]
    for path in targets:
        try:
            env = open_object(config, path, object_scale)
        except (BankError, ObjectLoadError, FileNotFoundError) as error:
            print(f"{path}: skipped ({error})", flush=True)
            failures.append({"object": str(path), "reason": str(error)})
            continue
        if config.holdout_views is not None:
            try:  # a bank without the grid is the config's problem, not the object's: the run stops
                env.holdout_views(config.holdout_views)
            except BankError:
                env.close()
                raise
        try:
            yield path, env
        finally:
            env.close()
