# The paper's NUM dataset (PROTOCOL §2): the 13 NMR categories of a local ShapeNetCore v2 folder, 100
# instances each, all 48 input views × 48 anchors, 64 px, car and chair held out. For a GPU machine:
#   python -m data_gen generate --config configs/data/paper.yaml --render.device GPU --workers 4
# ShapeNet cannot be downloaded here: objects.root must point at your copy (a missing folder is an error
# naming it, never a silent fallback). LPIPS labels need local LPIPS-VGG weights (lpips_weights).
out_dir: data/num
objects:
  source: shapenet
  root: data/ShapeNetCore.v2
  categories: [airplane, bench, cabinet, car, chair, display, lamp, loudspeaker, rifle, sofa, table, telephone,
               watercraft]
  instances_per_category: 100
  seed: 0
render:
  resolution_px: 64
  samples: 16
  lighting: default
splits:
  heldout_categories: [car, chair]
  train_fraction: 0.8
  val_fraction: 0.1
  seed: 0
input_views: null  # all 48 canonical anchors
nsides: [1, 2, 3]  # the anchor-count ablation reads 12 / 48 / 108 anchors from the same renders
lpips_weights: null  # a local LPIPS-VGG weights file adds the LPIPS labels
synthesizer: data_gen.synthesize.DepthSplatSynthesizer
objects_per_shard: 16
