"""Training steps/s of UPNet through Lightning vs a plain PyTorch loop on the same batches.

    python benchmarks/train_step.py [--models vit-ti-64,vit-s-224]

For the quickstart's ViT-Ti/8 at 64 px and the paper's ViT-S/16 at 224 px, in one run. Both loops run
the same model architecture (fresh copies, same seed), optimiser and in-memory batches (the images
already transformed: the transform costs both loops alike); the ratio is Lightning's overhead
(target ≤ 1.05×). UPNet's step logs its loss to the progress bar every step and its split metrics once
an epoch; the plain loop updates the same metrics.
"""

from __future__ import annotations

import argparse
import copy
import time

import lightning.pytorch as pl
import torch
from torch.utils.data import DataLoader, Dataset

from pun_lightning.training import UPNet


class _Batches(Dataset):
    def __init__(self, batches):
        self.batches = batches

    def __len__(self):
        return len(self.batches)

    def __getitem__(self, index):
        return self.batches[index]


#: (label, backbone, image size, patch size, batch size, timed steps): the quickstart's model and the paper's
MODELS = {
    "vit-ti-64": ("ViT-Ti/8 at 64 px (quickstart)", "vit_tiny_patch16_224", 64, 8, 32, 20),
    "vit-s-224": ("ViT-S/16 at 224 px (paper)", "vit_small_patch16_224", 224, 16, 8, 8),
}


def _plain_rate(model: UPNet, batches: list[dict], steps: int) -> float:
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4, weight_decay=1e-4)
    model.train()
    for index, batch in enumerate(batches):
        if index == 2:
            start = time.perf_counter()
        prediction = model.net(batch["image"])
        loss = torch.nn.functional.mse_loss(prediction, batch["target"])
        model.metrics["split_train"].update(prediction.detach(), batch["target"])  # what UPNet's step also does
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    return steps / (time.perf_counter() - start)


def _lightning_rate(model: UPNet, batches: list[dict], steps: int) -> float:
    class _Timer(pl.Callback):
        def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
            if batch_idx == 2:
                self.start = time.perf_counter()

        def on_train_epoch_end(self, trainer, pl_module):
            self.rate = steps / (time.perf_counter() - self.start)

    timer = _Timer()
    trainer = pl.Trainer(
        accelerator="cpu",
        max_epochs=1,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        callbacks=[timer],
    )
    trainer.fit(model, DataLoader(_Batches(batches), batch_size=None))
    return timer.rate


def measure(model_name: str, repeats: int) -> tuple[float, float]:
    """Steps/s of the plain loop and of Lightning on the same in-memory batches (2 warm-up steps each),
    each the best of ``repeats`` runs, the two alternating (so that neither gets the warmer machine)."""
    _, backbone, image_size, patch_size, batch_size, steps = MODELS[model_name]
    torch.manual_seed(0)
    kwargs = {"img_size": image_size, "patch_size": patch_size}
    batches = [
        {"image": torch.randn(batch_size, 3, image_size, image_size), "target": 15 + 5 * torch.rand(batch_size, 48)}
        for _ in range(steps + 2)
    ]
    model = UPNet(backbone=backbone, backbone_kwargs=kwargs)
    plain, lightning = [], []
    for _ in range(repeats):
        plain.append(_plain_rate(copy.deepcopy(model), batches, steps))
        lightning.append(_lightning_rate(copy.deepcopy(model), batches, steps))
    return max(plain), max(lightning)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", default=",".join(MODELS), help=f"comma-separated, of {list(MODELS)}")
    parser.add_argument("--repeats", type=int, default=2, help="runs of each loop, alternating; the best is given")
    args = parser.parse_args()
    print(f"torch threads {torch.get_num_threads()}")
    for name in args.models.split(","):
        label, _, _, _, batch_size, steps = MODELS[name]
        plain_rate, lightning_rate = measure(name, args.repeats)
        print(
            f"{label}, batch {batch_size}, {steps} steps: plain PyTorch {plain_rate:.3f} steps/s; Lightning "
            f"{lightning_rate:.3f} steps/s; Lightning takes {plain_rate / lightning_rate:.3f}× the plain loop's time "
            f"(overhead {100 * (plain_rate / lightning_rate - 1):+.1f} %; target ≤ 1.05×)"
        )


if __name__ == "__main__":
    main()
