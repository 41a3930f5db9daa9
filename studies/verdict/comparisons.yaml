# What the verdict's report compares: data of this study, read by report.py.
#
# headline: method − baseline at a number of views, per suite and over both suites' objects.
#   "@mean" / "@best": each object's mean / best of the rotations of the lattice (the registry's
#   `rotation` method, uniform-rotation); "@better": the better of the coverage baselines (uniform and
#   farthest), chosen on the objects both ran. A reference baseline at 2.732 minus itself at 2 is the
#   radius effect: the same directions, the crop removed.
headline:
  - [pun, uniform, 5]
  - [pun, uniform, 10]
  - [pun, uniform, 20]
  - [pun, uniform-budget, 5]
  - [pun, uniform-budget, 10]
  - [pun, farthest, 20]
  - [pun, "@better", 20]
  - [pun, random, 20]
  - [pun, tammes-ref, 20]
  - [pun, random-ref, 20]
  - [pun, tammes-ref-continuous, 20]
  - [pun, fibonacci-ref, 20]
  - [pun, tammes-ref@r2.732, 20]
  - [pun, random-ref@r2.732, 20]
  - [pun, tammes-ref-continuous@r2.732, 20]
  - [pun, fibonacci-ref@r2.732, 20]
  - [tammes-ref@r2.732, tammes-ref, 20]
  - [random-ref@r2.732, random-ref, 20]
  - [tammes-ref-continuous@r2.732, tammes-ref-continuous, 20]
  - [fibonacci-ref@r2.732, fibonacci-ref, 20]
  - [pun-polar, pun, 20]
  - ["@best", "@mean", 20]
  - [pun, "@mean", 20]
  - [pun, "@best", 20]
  - [uniform, "@mean", 20]
  - [pun-oracle, uniform, 20]
  - [pun-oracle, "@mean", 20]
  - [all-eval, "@mean", 20]
  - [pun, wd, 20]
  - [pun, activenerf, 20]
  - [pun, nvf, 20]
  - [uniform, wd, 20]
  - [uniform, activenerf, 20]
  - [uniform, nvf, 20]

# seed_pairs: split seed by seed (seed s of one with seed s of the other). PUN's variants and the
# correctly placed baselines share a seed's candidates and first view; the reference's random draws have
# no candidates (the seed is their draw), so there the pairing is by the seed's number.
seed_pairs:
  - [pun, uniform]
  - [pun, farthest]
  - [pun, random]
  - [pun-polar, uniform]
  - [pun-oracle, uniform]
  - [pun, random-ref]
  - [pun, random-ref@r2.732]

# curves: the methods drawn against the number of views (a name ending in -ref dashed).
curves: [pun, pun-polar, pun-oracle, uniform, uniform-budget, farthest, random, random-ref, tammes-ref, fibonacci-ref]

# pairs: the figure's baselines, PUN − each at pair_views views, per object.
pairs: [uniform, farthest, random-ref, tammes-ref, tammes-ref@r2.732]
pair_views: 20
# the cropping panel: lattice − this radius-2 set, and PUN − the lattice, against the edge covered at 2
cropped_baseline: tammes-ref

# headroom: the methods drawn against the rotations of the lattice, as [method, marker, colour].
headroom:
  - [uniform, x, C1]
  - [pun, o, C0]
  - [pun-oracle, "^", C2]
  - [all-eval, _, black]
