# The heuristic baselines and frontier exploration on AVD-style graph scenes: procedural flats
# pre-rendered once into viewpoint graphs (0.3 m hops, 12 views per node).
#
#   explore scenes build --split test          # optional: the first run builds the caches itself
#   explore run experiments/graph_quickstart.yaml
#
# Real AVD scans instead: backend options {avd_root: /data/ActiveVisionDataset} and
# scenes: {set: "avd:/data/ActiveVisionDataset", split: test}.
name: graph-quickstart
backend:
  id: graph
  options: {source_backend: pybullet, progress: false}
scenes: {set: "graph:procedural-small", split: test, count: 2}
env:
  profile: avd-like        # 0.3 m forward, 30 deg turns, 0.05 m map cells (paper Sections 2.2-2.3)
  max_steps: 200
methods:
  - {name: random-actions, policy: random-actions}
  - {name: forward-action-plus, policy: forward-action-plus}
  - {name: frontier, policy: frontier}
metrics:
  - area-visited
  - objects-visited
seeds: [0, 1]
episodes: 1
interval_steps: [50, 100, 200]
executor: {type: process}
