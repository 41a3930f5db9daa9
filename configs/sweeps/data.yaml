# Ablation: training-set size, instances per category 3 / 4 / 8 (1 / 2 / 6 of them in train; 2 leave
# a category no val or test object, which the sweep refuses), 3 training
# seeds each, CPU tier: one dataset per size, 3-epoch fits, the held-out Pearson of `test`
# (models/<hash>/model.json) and PUN on 2 validation objects (the same objects for every size: the
# banks come from configs/data/quickstart.yaml).
#   python -m pun_lightning sweep run --config configs/sweeps/data.yaml
name: data
out_dir: runs/sweeps/data
fit: configs/quickstart.yaml
evaluate: configs/avs/quickstart_rf.yaml
test_after_fit: true
fixed:
  fit.trainer.max_epochs: 3
  evaluate.methods: [pun]
  evaluate.score_at: [20]
  evaluate.max_objects: 2
grid:
  generate.objects.instances_per_category: [3, 4, 8]  # 3: the fewest that give each category val and test objects
  fit.seed_everything: [0, 1, 2]
reference: {generate.objects.instances_per_category: 8}
executor: {name: local, workers: 1}
