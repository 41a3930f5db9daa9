# The paper's evaluation protocol on the quickstart data, CPU tier: NUM-inst (novel instances: the test
# split) and NUM-cat (novel categories: the held-out car and chair), every method scored with a radiance
# field trained from scratch on the chosen views. One command, after fit:
#   python -m pun_lightning fit --config configs/quickstart.yaml        # first (the model)
#   python -m pun_lightning evaluate --config configs/avs/quickstart_protocol.yaml
# Writes runs/avs/quickstart_protocol/protocol.md (both tables at 20 views next to the paper's PSNR, the
# paired differences with bootstrap intervals, the PUN-to-WD/ActiveNeRF/NVF speed ratios of this run) and
# one folder per suite. The retraining baselines cost minutes an object on 2 cores, so they run on each
# suite's first object only (max_objects_per_method). Measured time: studies/quickstart_protocol/README.md.
# The GPU tier at the paper's scale: configs/avs/paper.yaml.
# Keys not set here are evaluate's defaults (`python -m pun_lightning evaluate --print_config`).
out_dir: runs/avs/quickstart_protocol
ckpt: runs/quickstart/**/checkpoints/last.ckpt  # newest match
suites:
  num-inst: {banks: data/banks/quickstart-test, bank_config: configs/bank/quickstart_test.yaml, max_objects: 3}
  num-cat: {banks: data/banks/quickstart-heldout, bank_config: configs/bank/quickstart_heldout.yaml, max_objects: 3}
methods: [pun, random, uniform, farthest, wd, activenerf, nvf, all-eval]
max_objects_per_method: {wd: 1, activenerf: 1, nvf: 1}
seeds: [0]
score_at: [10, 20]
backbone: radiance-field
# A 96³ grid with view-dependent colour (SH degree 1, its higher coefficients at 0.05× the step), 300 Adam
# steps from scratch, the first 60 % of them on the 32³ coarse grid (whose samples are 3× farther apart),
# 40 a view warm-started. Chosen on the 2 validation objects with 64-sample ground truth
# (studies/scorer_settings/README.md): 9.9 s a 20-view
# fit against the old field's 21.5 s in the same run, all-eval 2.05 dB above uniform's 20 views, uniform
# +1.28 dB from 10 to 20. The verdict (quickstart_verdict.yaml) keeps coarse_fraction 0.4: its cells.
radiance_field: {resolution: 96, hull_resolution: 96, sh_degree: 1, sh_step: 0.05, coarse_fraction: 0.6}
