# Frontier vs forward-action PointNav on the difficult episodes only (issue 11's quality target):
# experiments/pointnav_graph.yaml without the random-actions method, so the 48 paired exploration
# episodes (6 test scenes x 2 seeds x 2 episodes x 2 methods) fit a shared CPU.
#
#   nice -n 10 explore run experiments/pointnav_graph_difficult.yaml
#
# PointNav after exploration on AVD-style graph scenes (paper Sec. 4.2, Appendix "Navigation
# pipeline"): each exploration episode is followed, at every interval step T_exp, by PointNav from
# the start p0 to goals found automatically as *difficult* (an agent that assumes unknown space is
# free would be misled; docs/method.md "PointNav"). avd-like: map frozen after exploration, STOP
# within 0.5 m, T_nav 200.
#
#   explore scenes build --split test        # optional: the first run builds the graph caches
#   explore run experiments/pointnav_graph.yaml
#
# pointnav_spl_difficult / pointnav_success_difficult average over the difficult goals only;
# pointnav_spl / pointnav_success over all goals (difficult first, then the fallback goals of
# starts with too few difficult ones); pointnav_difficult_fraction says how many were difficult.
name: pointnav-graph-difficult
backend:
  id: graph
  options: {source_backend: pybullet, progress: false}
scenes: {set: "graph:procedural-small", split: test, count: 6}
env:
  profile: avd-like
  max_steps: 200
methods:
  - {name: forward-action, policy: forward-action}
  - {name: frontier, policy: frontier}
metrics:
  - area-visited
tasks:
  - {id: pointnav, options: {goals: 4}}
seeds: [0, 1]
episodes: 2
interval_steps: [50, 100, 200]
executor: {type: process, workers: 1}
