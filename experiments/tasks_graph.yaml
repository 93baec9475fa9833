# Downstream tasks after exploration on AVD-style graph scenes (paper Sec. 4.2): view
# localization (PSR@k) and reconstruction (precision@K), whose models are trained here first.
#
#   explore train experiments/tasks_graph.yaml   # trains R + P and the reconstruction model on
#                                                # the train split (resumable; a few minutes on a CPU)
#   explore run experiments/tasks_graph.yaml     # explores the test scenes, runs both tasks at
#                                                # every interval step
#
# Checkpoints: runs/tasks-graph/checkpoints/tasks/<task id>/ (recorded in task-checkpoints.json);
# TensorBoard logs beside them. experiments/ppo_reconstruction_graph.yaml trains PPO with the
# reconstruction reward on the model trained here.
name: tasks-graph
backend:
  id: graph
  options: {source_backend: pybullet, progress: false}
scenes: {set: "graph:procedural-small", split: test, count: 4}
env:
  profile: avd-like
  max_steps: 200
methods:
  - {name: random-actions, policy: random-actions}
  - {name: frontier, policy: frontier}
metrics:
  - area-visited
tasks:
  - id: view-localization
    # tuned on the val split (paper: threshold 0.95, top_k 10, sign decoding, no depth check;
    # docs/benchmarks.md "Downstream tasks", docs/method.md "View localization")
    options: {threshold: 0.5, top_k: 20, inlier_radius_m: 1.0, beta_decoding: expected, depth_check: true}
    # P reads depth (pose_depth); scenes.count limits the train split too, so 4 train scenes here
    trainer: {id: view-localization, options: {scenes: 40, anchors_per_scene: 600, iterations: 2000, pose_depth: true}}
  - id: reconstruction
    trainer: {id: reconstruction, options: {scenes: 8, episodes_per_scene: 2, iterations: 600}}
seeds: [0]
episodes: 1
interval_steps: [100, 200]
executor: {type: process}
