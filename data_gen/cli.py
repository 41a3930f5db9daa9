"""``python -m data_gen {generate,merge,verify,import-num,bank,complexity}``: build, combine, check and
import NUM shards, render view banks for active view selection, and relate view complexity to the
labels.

    python -m data_gen generate --config configs/data/quickstart.yaml [--workers 2]
    python -m data_gen generate --config ... --shard-index $SLURM_ARRAY_TASK_ID --num-shards 16
    python -m data_gen merge data/quickstart          # after all parts of a job array are done
    python -m data_gen verify data/quickstart
    python -m data_gen import-num --src /data/NUM --out data/num_official
    python -m data_gen bank --config configs/bank/quickstart.yaml   # view banks of validation objects
    python -m data_gen complexity data/num_fixture --out runs/complexity   # complexity against the labels

Every key of a generate config is also a command-line option (``--render.samples 4``); ``--help``
lists them with their documentation, ``--print_config`` prints the resolved config.

The parser needs only the config classes; each command imports what it runs (Blender, torch, the
metrics) when it runs, so that ``--help`` and a wrong option answer in about a second.
"""

from __future__ import annotations

import dataclasses
import errno
import sys
from collections.abc import Sequence
from pathlib import Path

import yaml
from jsonargparse import ActionConfigFile, ArgumentParser, get_loader, set_loader

from data_gen.bank import BankConfig
from data_gen.config import GenerateConfig, config_from_dict
from data_gen.splits import SplitConfig
from pun_lightning.settings import check_config_files, refusal, refusing_duplicate_keys


def _parser() -> ArgumentParser:
    # a key set twice in any YAML jsonargparse reads is refused (pun_lightning.app.config_files, for data_gen)
    set_loader("yaml", refusing_duplicate_keys(get_loader("yaml")), (yaml.YAMLError,))
    parser = ArgumentParser(prog="python -m data_gen", description=__doc__.splitlines()[0])
    subcommands = parser.add_subcommands(dest="command")

    make = ArgumentParser(description="Generate (or resume) NUM shards from a data config.")
    make.add_argument("--config", action=ActionConfigFile, help="a data config YAML (configs/data/*.yaml)")
    make.add_class_arguments(GenerateConfig, as_positional=False)
    make.add_argument("--workers", type=int, default=1, help="local processes, one Blender each")
    make.add_argument("--shard-index", "--shard_index", dest="shard_index", type=int, default=0,
                      help="this job's part, 0-based (a job array's task id)")  # fmt: skip
    make.add_argument("--num-shards", "--num_shards", dest="num_shards", type=int, default=1,
                      help="number of parts the plan is split into")  # fmt: skip
    make.add_argument("--progress", type=bool, default=True, help="show a progress bar")
    make.add_argument("--overwrite", type=bool, default=False,
                      help="remove a dataset already in out_dir (another config's or producer's) first")  # fmt: skip
    subcommands.add_subcommand("generate", make, help="render and score objects into shards")

    combine = ArgumentParser(description="Write manifest.json from the sidecars of every part.")
    combine.add_argument("out_dir", type=str, help="the dataset folder")
    subcommands.add_subcommand("merge", combine, help="combine the parts of a job array into one manifest")

    check = ArgumentParser(description="Decode every sample and check it against the manifest.")
    check.add_argument("out_dir", type=str, help="the dataset folder")
    subcommands.add_subcommand("verify", check, help="check a dataset; exits non-zero on the first problem")

    official = ArgumentParser(description="Convert the official NUM release into this project's shards.")
    official.add_argument(
        "--src", type=str, required=True, help="folder with <synset>/<instance>/{images,uncertainties}"
    )
    official.add_argument("--out", type=str, required=True, help="output dataset folder")
    official.add_argument("--objects_per_shard", type=int, default=8)
    official.add_argument("--heldout_categories", type=list[str], default=["car", "chair"])
    official.add_argument("--split_seed", type=int, default=0)
    official.add_argument("--overwrite", type=bool, default=False,
                          help="remove a dataset already in --out first (the only way to replace one)")  # fmt: skip
    subcommands.add_subcommand("import-num", official, help="import the official NUM folder layout")

    bank = ArgumentParser(description="Render view banks (dense views, evaluation views, mesh) of one split.")
    bank.add_argument("--config", action=ActionConfigFile, help="a bank config YAML (configs/bank/*.yaml)")
    bank.add_class_arguments(BankConfig, as_positional=False)
    bank.add_argument("--progress", type=bool, default=True, help="show a progress bar")
    bank.add_argument("--overwrite", type=bool, default=False,
                      help="render again the banks in out_dir that were made with other settings")  # fmt: skip
    subcommands.add_subcommand("bank", bank, help="render view banks for active view selection")

    analysis = ArgumentParser(description="Correlate each anchor's view complexity with its UMap labels.")
    analysis.add_argument("dataset", type=str, help="the dataset folder")
    analysis.add_argument("--out", type=str, default=None, help="folder for complexity.csv and complexity.png")
    subcommands.add_subcommand("complexity", analysis, help="view complexity against the UMap labels")
    return parser


def _dataset_config(namespace) -> GenerateConfig:
    data = namespace.as_dict()
    return config_from_dict({field.name: data[field.name] for field in dataclasses.fields(GenerateConfig)})


def main(args: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status. A full disk, or a render device that is not there, is one line."""
    try:
        return _main(args)
    except ValueError as error:  # bad input (a render device, a synthesizer, a setting): one line
        raise refusal("data_gen", error) from None
    except OSError as error:
        if error.errno != errno.ENOSPC:
            raise
        where = f" writing {error.filename}" if error.filename else ""
        raise SystemExit(f"data_gen: no space left on the device{where}; free some space and run the same command "
                         "again: the finished shards are kept") from None  # fmt: skip


def _main(args: Sequence[str] | None = None) -> int:
    parser = _parser()
    check_config_files(list(sys.argv[1:] if args is None else args))
    namespace = parser.parse_args(args)
    command = namespace.command
    options = namespace[command]
    if command == "generate":
        from data_gen.generate import generate
        from data_gen.shards import FolderInUseError

        config = _dataset_config(options)
        try:
            manifest = generate(config, options.workers, options.shard_index, options.num_shards, options.progress,
                                options.overwrite)  # fmt: skip
        except KeyboardInterrupt:
            print(f"generate: interrupted; the finished shards in {config.out_dir} are kept: run the same command "
                  "to go on", file=sys.stderr)  # fmt: skip
            return 130
        except FolderInUseError as error:
            print(f"generate: {error}", file=sys.stderr)
            return 2
        if manifest is None:
            print(f"part {options.shard_index + 1}/{options.num_shards} done; run `python -m data_gen merge "
                  f"{config.out_dir}` when every part has finished")  # fmt: skip
        else:
            counts = ", ".join(f"{split} {entry['samples']}" for split, entry in manifest["splits"].items())
            print(f"{config.out_dir}: manifest written ({counts} samples, {len(manifest['failures'])} failures)")
            if manifest["failures"]:  # recorded in the manifest; the run went on, and says so in its status
                return 1
        return 0
    if command == "merge":
        from data_gen.shards import merge

        manifest = merge(options.out_dir)
        print(f"{options.out_dir}: manifest written ({len(manifest['shards'])} shards)")
        return 0
    if command == "verify":
        from data_gen.verify import VerificationError, verify

        try:
            report = verify(options.out_dir)
        except VerificationError as error:
            print(f"verify: {error}", file=sys.stderr)
            return 1
        print(f"{options.out_dir}: {report}")
        return 0
    if command == "import-num":
        from data_gen.import_num import import_num

        splits = SplitConfig(heldout_categories=tuple(options.heldout_categories), seed=options.split_seed)
        from data_gen.shards import FolderInUseError

        try:
            manifest = import_num(options.src, options.out, splits, options.objects_per_shard, options.overwrite)
        except (FolderInUseError, ValueError, FileNotFoundError) as error:  # bad input: one line
            print(f"import-num: {str(error).removeprefix('import-num: ')}", file=sys.stderr)
            return 2
        print(f"{options.out}: imported {sum(s['samples'] for s in manifest['splits'].values())} samples, "
              f"{len(manifest['failures'])} problems")  # fmt: skip
        return 0 if not manifest["failures"] else 1
    if command == "bank":
        from data_gen.bank import make_banks

        data = options.as_dict()
        config = BankConfig(**{field.name: data[field.name] for field in dataclasses.fields(BankConfig)})
        index = make_banks(config, options.progress, options.overwrite)
        print(f"{config.out_dir}: {len(index['banks'])} banks, {len(index['failures'])} failures")
        return 0 if not index["failures"] else 1
    if command == "complexity":
        from data_gen.complexity import analyse, read_dataset, table_md, write_outputs
        from pun_lightning.formats.shards import DatasetError

        try:
            data = read_dataset(options.dataset)
        except (DatasetError, OSError) as error:
            print(f"complexity: {error}", file=sys.stderr)
            return 1
        rows = analyse(data)
        print(table_md(rows))
        if options.out:
            for path in write_outputs(Path(options.dataset).name, data, rows, options.out):
                print(f"written: {path}")
        return 0
    raise AssertionError(command)
