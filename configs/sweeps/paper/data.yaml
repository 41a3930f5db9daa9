# Ablation: training-set size at the paper's scale. UPNet (configs/upnet_paper.yaml, 3 training
# seeds each) trained on 10 / 20 / 40 / 80 of the 80 train instances of each NUM category
# (`data.train_objects_per_category`: the first by name, so each set is part of the next) of one
# dataset (configs/data/paper.yaml, data/num), with the epochs scaled so that every size gets the
# paper's optimiser steps (800 / 400 / 200 / 100 epochs); evaluated on configs/avs/paper.yaml's suites,
# whose test and held-out objects no size trains on. models.md has the test and held-out Pearson.
#   python -m pun_lightning sweep run --config configs/sweeps/paper/data.yaml
include: ../include/slurm_gpu.yaml  # the Slurm executor of the GPU tier
name: paper-data
out_dir: runs/sweeps/paper-data
fit: configs/upnet_paper.yaml
evaluate: configs/avs/paper.yaml
test_after_fit: true
fixed:
  evaluate.methods: [pun]
zip:
  - fit.data.train_objects_per_category: [10, 20, 40, 80]
    fit.trainer.max_epochs: [800, 400, 200, 100]
    fit.trainer.check_val_every_n_epoch: [8, 4, 2, 1]  # 100 validations in each fit
grid:
  fit.seed_everything: [0, 1, 2]
reference: {fit.data.train_objects_per_category: 80}
