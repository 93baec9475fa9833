# PPO on the smooth-coverage reward within a 2-core CPU budget (docs/benchmarks.md, "Learning"):
# 40 procedural-small train scenes, 2 training seeds x 15 minutes, evaluated on the 10 test
# scenes at T = 200 beside random-actions and forward-action-plus (2 episodes x 10 scenes x 2 seeds).
#
#   explore scenes build --split train && explore scenes build --split test   # optional, once
#   explore train experiments/ppo_smooth_coverage_cpu.yaml   # resumable: rerun to continue
#   explore run experiments/ppo_smooth_coverage_cpu.yaml
#
# CPU-budget settings (the paper's defaults stay the code defaults): the network pools its 84x84
# inputs 3x (28x28) before the small CNNs and uses 256-D fused/GRU layers, 128-D heads;
# 16 envs stepped by 2 worker processes (8 each, one shared-memory batch) so the learner's
# forward runs at batch 16 (32, the paper's AVD number, ran 4 % more env steps/s but half the
# updates in the 15 minutes and learned less: docs/benchmarks.md "Learning throughput"); lr 5e-4; overlap: true collects the next rollout while
# the learner updates (one update of policy lag, docs/method.md "Overlapped rollouts"), in a forked
# child process (overlap_in: auto), whose env workers and itself run at nice +5 (rollout_nice: 5) so
# that the update, the critical path, wins the core: 740-844 env steps/s over the 15 minutes;
# encoder_precision: bfloat16 runs the image encoders in bfloat16 (fast on CPUs with AVX512-BF16/AMX;
# use float32 elsewhere; docs/method.md "Mixed-precision encoders"). Everything else is the paper's:
# clip 0.2, 4 epochs, 4 recurrent mini-batches, value 0.5, entropy 0.01, gamma 0.99, GAE 0.95, rollout 50.
name: ppo-smooth-coverage-cpu
backend:
  id: graph
  options: {source_backend: pybullet, progress: false}
scenes: {set: "graph:procedural-small", split: test}   # all of a split: training takes the 40 train scenes, evaluation the 10 test ones
env:
  profile: avd-like
  max_steps: 200
methods:
  - name: ppo-smooth-coverage
    policy: {id: learned, options: {downsample: 3, fused_dim: 256, hidden_dim: 256, head_dim: 128}}
    reward: smooth-coverage
    trainer:
      id: ppo
      options: {total_steps: 10000000, time_budget_minutes: 15, num_envs: 16, vectorization: batched,
                num_workers: 2, rollout_length: 50, num_mini_batch: 4, lr: 5.0e-4, checkpoint_every: 10,
                overlap: true, encoder_precision: bfloat16, rollout_nice: 5}
  - {name: random-actions, policy: random-actions}
  - {name: forward-action-plus, policy: forward-action-plus}
metrics:
  - area-visited
seeds: [0, 1]
episodes: 2
interval_steps: [50, 100, 200]
executor: {type: process}
