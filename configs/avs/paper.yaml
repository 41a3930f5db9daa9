# The paper's evaluation protocol at its scale, for a CUDA machine: NUM-inst and NUM-cat (PROTOCOL §5),
# every method scored at 512 px, three selection seeds, 20 views from 512 candidates.
#   python -m pun_lightning fit --config configs/upnet_paper.yaml --data.root data/num   # the model
#   python -m pun_lightning evaluate --config configs/avs/paper.yaml
# The banks come from configs/data/paper.yaml (a local ShapeNetCore v2 folder). The built-in backbone is the
# radiance field on CUDA at 128³; the paper's own (instant-NGP through nerfstudio, in its own environment)
# is `--backbone nerfstudio --nerfstudio '{ns_train: /path/to/ns-train, ns_eval: /path/to/ns-eval}'`
# (docs/avs.md, "Scoring with nerfstudio"). Not yet run by this project: no GPU was lent to it so far.
# Keys not set here are evaluate's defaults (`python -m pun_lightning evaluate --print_config`).
out_dir: runs/avs/paper
ckpt: runs/upnet_paper/**/checkpoints/last.ckpt  # newest match
suites:
  num-inst: {banks: data/banks/paper-test, bank_config: configs/bank/paper_test.yaml}
  num-cat: {banks: data/banks/paper-heldout, bank_config: configs/bank/paper_heldout.yaml}
methods: [pun, random, uniform, farthest, wd, activenerf, nvf, all-eval]
score_at: [2, 5, 10, 15, 20]
backbone: radiance-field
radiance_field:
  device: cuda
  resolution: 128
  coarse_resolution: 64
  hull_resolution: 128
  iterations: 2000
  iterations_per_view: 200
  rays_per_step: 8192
  render_batch: 65536
