"""The method and backbone registries: a method or backbone added in one place reaches every command,
and ``evaluate``, ``select`` and the rollout callback run one loop (the same views and scores)."""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest

from callbacks import AVSRollout
from pun_lightning.app import avs_cli
from pun_lightning.app.evaluate import EvaluateConfig, evaluate
from pun_lightning.app.parts import load_model_umaps
from pun_lightning.avs.backbones import BackboneEntry, backbone_names, register_backbone, unregister_backbone
from pun_lightning.avs.methods import (
    Method,
    get_method,
    list_methods,
    method_names,
    register_method,
    unregister_method,
)
from pun_lightning.avs.policy import PolicyConfig
from pun_lightning.avs.selectors import PUNSelector
from pun_lightning.formats.banks import find_banks

TINY_FIELD = {
    "resolution": 16,
    "coarse_resolution": 8,
    "iterations": 40,
    "iterations_per_view": 4,
    "rays_per_step": 512,
    "hull_resolution": 16,
}


#: What every small evaluate of these tests shares: one seed, coarse coverage, few surface samples.
SMALL = {"seeds": [0], "coverage_px": 32, "surface_samples": 500}


def select(bank, method: str, views: int, candidates: int, log, *extra: str):
    """``select``'s settings for one bank (``select_config``: the command line's parsing)."""
    return avs_cli.select_config(["--object", str(bank), "--method", method, "--num-views", str(views),
                                  "--num-candidates", str(candidates), "--log", str(log), *extra])  # fmt: skip


@pytest.fixture(scope="module")
def one_bank(tiny_banks, tiny_data_config, tmp_path_factory):
    """A folder with one of the tiny banks, and its view pool at radius 2 (where the reference's baselines
    observe): every caller sees the same single object."""
    from data_gen.bank import BankConfig, make_banks

    folder = tmp_path_factory.mktemp("one-bank")
    bank = find_banks(tiny_banks)[0]
    shutil.copytree(bank, folder / bank.name)
    make_banks(
        BankConfig(str(folder), str(tiny_data_config), "test", max_objects=1, num_views=96, pool_radii=[2.0]),
        progress=False,
    )
    return folder


def _toy_model_method(spec, overrides, parts):
    """A model-driven method that is not PUN's default: the ``last`` aggregation on UPNet's maps."""
    if parts.model is None:
        raise ValueError(f"method {spec!r} needs a model (--ckpt)")
    return PUNSelector(spec, parts.model, PolicyConfig(metric=parts.model.metric, aggregation="last"))


@pytest.fixture
def toy_methods():
    """Two methods registered in one place: ``toy-last`` (reads the model) and ``toy-retrain`` (needs a
    retrained backbone, so it cannot choose from a user's captures)."""
    register_method(Method("toy-last", _toy_model_method, "model", "PUN's last map only (a test method)"))
    register_method(
        Method(
            "toy-retrain",
            lambda spec, overrides, parts: get_method("wd").factory("wd", {}, parts),
            "backbone",
            "wd under another name (a test method)",
        )
    )
    yield
    unregister_method("toy-last")
    unregister_method("toy-retrain")


def test_the_traits_of_the_registered_methods():
    assert method_names() == (
        "pun",
        "pun-polar",
        "pun-oracle",
        "random",
        "uniform",
        "farthest",
        "all-eval",
        "wd",
        "activenerf",
        "nvf",
        "uniform-budget",
        "uniform-rotation",
        "random-ref",
        "tammes-ref",
        "tammes-ref-continuous",
        "fibonacci-ref",
        "cap-lattice",
        "greedy-field",
    )
    assert method_names(needs="truth") == ("greedy-field",)
    assert method_names(default=True) == ("pun", "pun-oracle", "random", "uniform", "farthest", "all-eval")
    assert method_names(captures=True) == ("pun", "random", "uniform", "farthest")
    assert method_names(planned=True) == (
        "uniform-rotation",
        "random-ref",
        "tammes-ref",
        "tammes-ref-continuous",
        "fibonacci-ref",
    )
    assert method_names(sampler="polar_uniform") == ("pun-polar",)
    assert method_names(fixed_set=True) == ("all-eval",)
    assert [m.name for m in list_methods() if not m.cacheable] == ["pun", "pun-polar"]
    assert get_method("pun:small+all@0.2").name == "pun" and get_method("pun-oracle:disable+all").needs == "oracle"
    with pytest.raises(ValueError, match="only \\['pun', 'pun-polar', 'pun-oracle'\\] take a policy"):
        get_method("wd:small+all")
    with pytest.raises(ValueError, match="already registered"):
        register_method(get_method("pun"))


def test_a_method_added_in_one_place_reaches_every_command(toy_methods, tiny_checkpoint, one_bank, tmp_path, capsys):
    from pun_lightning import NextBestView
    from pun_lightning.app import next_view

    checkpoint, _ = tiny_checkpoint
    # --help and the error messages list it
    for main, args in ((avs_cli.main, ["select", "--help"]), (next_view.main, ["--help"])):
        with pytest.raises(SystemExit):
            main(args)
        assert "toy-last" in " ".join(capsys.readouterr().out.split())
    with pytest.raises(ValueError, match="toy-last"):
        get_method("nothing-like-it")
    # evaluate runs it (it needs the checkpoint: without one the config is refused, naming it)
    with pytest.raises(ValueError, match=r"methods \['toy-last'\] need a UPNet checkpoint"):
        EvaluateConfig(banks=str(one_bank), methods=["toy-last"])
    config = EvaluateConfig(
        out_dir=str(tmp_path / "eval"),
        ckpt=checkpoint,
        banks=str(one_bank),
        methods=["toy-last", "random"],
        num_views=3,
        num_candidates=16,
        score_at=[3],
        **SMALL,
    )
    result = evaluate(config, progress=False)
    assert {row["method"] for row in result["rows"]} == {"toy-last", "random"}
    assert "| toy-last | 3 |" in (tmp_path / "eval" / "table.md").read_text()
    assert "| toy-last | random |" in (tmp_path / "eval" / "wins.md").read_text()
    # select runs it
    options = select(find_banks(one_bank)[0], "toy-last", 3, 16, tmp_path / "toy.json", "--ckpt", checkpoint)
    run = avs_cli.select_command(options)
    assert len(run.views) == 3 and run.log.checkpoint == checkpoint
    # next-view accepts it by its traits (step by step, from images and a model), and refuses toy-retrain
    NextBestView.from_checkpoint(checkpoint, method="toy-last")
    with pytest.raises(
        ValueError,
        match=r"next-view chooses with one of \[.*'toy-last'\] .*toy-retrain needs a "
        r"radiance field retrained on rendered views",
    ):
        NextBestView.from_checkpoint(checkpoint, method="toy-retrain")
    # the rollout callback selects it again on every call (it reads the model in training), unlike random
    callback = AVSRollout(
        str(one_bank), objects=1, num_views=3, methods=("toy-last", "random"), score_at=(3,), num_candidates=16
    )
    model = load_model_umaps(checkpoint)
    for _ in range(2):
        callback.run(model, nside=2)
    assert {spec for _, spec in callback._model_free} == {"random"} and callback.last_reused == 1


class ToyBackbone:
    """A backbone in one module: a grey reconstruction (tests the registry, not a method)."""

    name = "toy-grey"
    needs_eval_views = False
    scores_itself = False

    def __init__(self, settings):
        self.grey = settings.grey

    def fit(self, views):
        grey = self.grey

        class Grey:
            def render(self, c2w, intrinsics, height, width):
                return np.full((len(c2w), height, width, 3), grey, np.float32)

            def points(self):
                return np.zeros((1, 3))

        return Grey()


@dataclasses.dataclass(frozen=True)
class ToyBackboneSettings:
    grey: float = 0.5


def test_a_backbone_added_in_one_place_runs_through_evaluate_and_select(one_bank, tmp_path):
    register_backbone(BackboneEntry("toy-grey", ToyBackboneSettings, ToyBackbone, "a grey image (a test)", "toy"))
    try:
        assert "toy-grey" in backbone_names()
        with pytest.raises(ValueError, match="an entry needs a settings dataclass, a factory and a note"):
            register_backbone(BackboneEntry("toy-bad", ToyBackboneSettings, ToyBackbone, "", "toy"))
        config = EvaluateConfig(
            out_dir=str(tmp_path / "eval"),
            banks=str(one_bank),
            methods=["random"],
            num_views=2,
            num_candidates=8,
            score_at=[2],
            backbone="toy-grey",
            **SMALL,
        )
        result = evaluate(config, progress=False)
        assert "reconstruction: a grey image (a test)" in (tmp_path / "eval" / "table.md").read_text()
        grey_psnr = result["rows"][0]["psnr"]
        options = select(find_banks(one_bank)[0], "random", 2, 8, tmp_path / "r.json", "--backbone", "toy-grey")
        run = avs_cli.select_command(options)
        assert run.scores[2]["psnr"] == pytest.approx(grey_psnr)
    finally:
        unregister_backbone("toy-grey")
    with pytest.raises(ValueError, match=r"backbone 'toy-grey' is not one of"):
        EvaluateConfig(banks=str(one_bank), methods=["random"], backbone="toy-grey")


@pytest.mark.slow  # every registered method, the two retraining baselines included, three times
def test_select_evaluate_and_the_callback_choose_and_score_alike_for_every_method(tiny_checkpoint, one_bank, tmp_path):
    checkpoint, _ = tiny_checkpoint
    methods = list(method_names())
    common = {"num_views": 3, "num_candidates": 16}
    config = EvaluateConfig(
        out_dir=str(tmp_path / "eval"),
        ckpt=checkpoint,
        banks=str(one_bank),
        methods=methods,
        seeds=[0],
        score_at=[3],
        surface_samples=2000,
        radiance_field=TINY_FIELD,
        **common,
    )
    evaluated = evaluate(config, progress=False)
    by_method = {row["method"]: row for row in evaluated["rows"]}
    callback = AVSRollout(
        str(one_bank), objects=1, methods=tuple(methods), score_at=(3,), seed=0, radiance_field=TINY_FIELD, **common
    )
    metrics, figures = callback.run(load_model_umaps(checkpoint), nside=2)
    ((_, chosen),) = figures.items()
    for method in methods:
        log = (tmp_path / "eval" / "logs").glob(f"*__{method}__s0.json")
        logged = np.asarray(json.loads(next(log).read_text())["steps"][0]["c2w"])
        field = json.dumps(TINY_FIELD)
        options = select(find_banks(one_bank)[0], method, 3, 16, tmp_path / f"{method}.json", "--ckpt", checkpoint,
                         "--radiance_field", field)  # fmt: skip
        selected = avs_cli.select_command(options)
        np.testing.assert_array_equal(selected.views.c2w[0], logged)
        np.testing.assert_allclose(selected.views.directions, chosen[method], err_msg=method)
        k = max(selected.scores)
        for column in ("psnr", "ssim", "vis"):  # select scores with its defaults; the image scores agree
            assert selected.scores[k][column] == pytest.approx(by_method[method][column]), (method, column)
        for column in ("psnr", "vis"):  # what the callback logs
            assert metrics[f"avs/{method}/{column}@{k}"] == pytest.approx(by_method[method][column]), (method, column)


def test_no_module_compares_a_method_or_backbone_name_outside_the_registries():
    """What a caller needs to know of a method or backbone is a trait of its registry entry: outside
    ``avs/methods.py`` and ``avs/backbones.py`` no comparison names one (``spec == "uniform"``)."""
    import ast
    from pathlib import Path

    from pun_lightning.avs.backbones import backbone_names
    from pun_lightning.avs.methods import method_names

    repo = Path(__file__).resolve().parents[2]
    names = set(method_names()) | set(backbone_names())
    registries = {repo / "pun_lightning/avs/methods.py", repo / "pun_lightning/avs/backbones.py"}
    found = []
    for package in ("pun_lightning", "callbacks", "data_gen"):
        for path in sorted((repo / package).rglob("*.py")):
            if path in registries:
                continue
            for node in ast.walk(ast.parse(path.read_text())):
                if not isinstance(node, ast.Compare):
                    continue
                for part in (node.left, *node.comparators):
                    constants = part.elts if isinstance(part, (ast.Tuple, ast.List, ast.Set)) else [part]
                    found += [f"{path.relative_to(repo)}:{node.lineno}: {c.value!r}" for c in constants
                              if isinstance(c, ast.Constant) and c.value in names]  # fmt: skip
    assert not found, "names compared outside the registries:\n" + "\n".join(found)
