# Ablation: training-set size, CPU tier. UPNet trained on 1 / 2 / 3 / 6 of the 6 train objects of each
# quickstart category (`data.train_objects_per_category`: the first by name, so each set is part of
# the next), 3 training seeds each, on one dataset (data/quickstart, the README's main job): the val,
# test and held-out objects are the same for every size, so the test and held-out Pearson of `test`
# (models.md) and PUN on 2 validation objects compare like with like. The epochs grow as the set
# shrinks (18 / 9 / 6 / 3), so every size gets about the same optimiser steps (72 / 63 / 66 / 63 at
# batch 32): the axis is the data, not the compute. Validation runs 3 times in each fit (every 6 / 3
# / 2 / 1 epochs), as in a 3-epoch fit: validating all 18 epochs of the smallest set made its fit
# 172 s against 76 s for the whole set (measured 2026-12-17), 36 min for the sweep.
#   python -m pun_lightning sweep run --config configs/sweeps/data.yaml
name: data
out_dir: runs/sweeps/data
fit: configs/quickstart.yaml
evaluate: configs/avs/quickstart_rf.yaml
test_after_fit: true
fixed:
  evaluate.methods: [pun]
  evaluate.score_at: [20]
  evaluate.max_objects: 2
zip:
  - fit.data.train_objects_per_category: [1, 2, 3, 6]
    fit.trainer.max_epochs: [18, 9, 6, 3]
    fit.trainer.check_val_every_n_epoch: [6, 3, 2, 1]
grid:
  fit.seed_everything: [0, 1, 2]
reference: {fit.data.train_objects_per_category: 6}
executor: {name: local, workers: 1}
