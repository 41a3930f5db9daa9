"""Training steps/s of UPNet through Lightning vs a plain PyTorch loop on the same batches.

    python benchmarks/train_step.py [--steps 20] [--backbone vit_tiny_patch16_224 --image-size 64 --patch-size 8]

Both loops run the same model architecture (fresh copies, same seed), optimiser and in-memory
batches; the ratio is Lightning's overhead (target ≤ 5%).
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--batch-size", type=int, default=32)
    parser.add_argument("--backbone", default="vit_tiny_patch16_224")
    parser.add_argument("--image-size", type=int, default=64)
    parser.add_argument("--patch-size", type=int, default=8)
    args = parser.parse_args()

    torch.manual_seed(0)
    kwargs = {"img_size": args.image_size, "patch_size": args.patch_size}
    batches = [
        {
            "image": torch.randn(args.batch_size, 3, args.image_size, args.image_size),
            "target": 15 + 5 * torch.rand(args.batch_size, 48),
        }
        for _ in range(args.steps + 2)
    ]
    model = UPNet(backbone=args.backbone, backbone_kwargs=kwargs)
    plain = copy.deepcopy(model)

    optimizer = torch.optim.AdamW(plain.parameters(), lr=1e-4, weight_decay=1e-4)
    plain.train()
    for index, batch in enumerate(batches):
        if index == 2:
            start = time.perf_counter()
        prediction = plain.net(batch["image"])
        loss = torch.nn.functional.mse_loss(prediction, batch["target"])
        plain.metrics["split_train"].update(prediction.detach(), batch["target"])  # what UPNet's step also does
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    plain_rate = args.steps / (time.perf_counter() - start)

    class _Timer(pl.Callback):
        def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
            if batch_idx == 2:
                self.start = time.perf_counter()

        def on_train_epoch_end(self, trainer, pl_module):
            self.rate = args.steps / (time.perf_counter() - self.start)

    timer = _Timer()
    trainer = pl.Trainer(accelerator="cpu", max_epochs=1, logger=False, enable_checkpointing=False,
                         enable_progress_bar=False, enable_model_summary=False, callbacks=[timer])  # fmt: skip
    trainer.fit(model, DataLoader(_Batches(batches), batch_size=None))
    print(f"plain PyTorch: {plain_rate:.2f} steps/s; Lightning: {timer.rate:.2f} steps/s; "
          f"overhead {100 * (plain_rate / timer.rate - 1):+.1f}%")  # fmt: skip


if __name__ == "__main__":
    main()
