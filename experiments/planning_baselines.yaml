# Planning baselines against the heuristics: frontier exploration (A* on the agent's own map)
# and the three oracles (true navigability), on procedural houses with the mp3d-like profile.
#
#   explore run experiments/planning_baselines.yaml   # then: explore report experiments/runs/planning-baselines
#
# The oracles are the normalisers of the visitation metrics (paper section 4.2) and the experts
# of imitation learning; frontier is the strong clean-depth baseline (paper Section 5).
name: planning-baselines
backend:
  id: pybullet
  options: {scene_set: procedural-small}
scenes: {set: procedural-small, split: test, count: 2}
env:
  profile: mp3d-like       # 0.25 m forward, 10 deg turns, 0.1 m map cells (paper Sections 2.2-2.3)
  max_steps: 500
methods:
  - {name: random-actions, policy: random-actions}
  - {name: forward-action-plus, policy: forward-action-plus}
  - {name: frontier, policy: frontier}
  - {name: oracle-random, policy: oracle-random}
  - {name: oracle-landmarks, policy: oracle-landmarks}
  - {name: oracle-objects, policy: oracle-objects}
metrics:
  - area-visited
  - objects-visited
  - landmarks-visited
seeds: [0, 1]
episodes: 1
interval_steps: [100, 250, 500]
executor: {type: process}
