"""The evaluation protocol of the paper (section 4.2): fixed test episodes, the best-oracle
normaliser and the noise robustness coefficient (NRC).

* **Fixed test episodes.** The start pose of test episode (scene, index) is a function of the
  scene and the index only (:func:`core.runner.episode_spec`); every method and every seed meets
  it, so the spread over seeds is the agent's, not the episode sampling's. The run folder keeps
  the start poses in ``test_episodes.json``.
* **Best-oracle normalisation** (``normalise: best-oracle``): the three oracles run once on the
  same episodes; their values are cached in ``oracle_values.jsonl`` in the run folder, and every
  row gains ``<value>_norm`` = value / best oracle's value on that episode at that step.
* **NRC** (``nrc: true``): every method runs a second time with ground-truth occupancy (the
  agent's map from the true pose and clean depth); NRC = area visited with the inferred map /
  area visited with the ground-truth map, per method (``nrc.csv``, and a table in
  ``summary.md``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from core.results import atomic_write_text, latest_attempts

TEST_EPISODES_FILE = "test_episodes.json"


def test_episodes(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """``{scene: {index: {"episode_seed", "start_pose"}}}`` from the finished rows of a run."""
    out: dict[str, dict[str, Any]] = {}
    for (_method, scene, _seed, index), attempt in sorted(latest_attempts(rows).items()):
        for row in attempt:
            if row.get("start_pose") is None:
                continue
            out.setdefault(scene, {})[str(index)] = {
                "episode_seed": row.get("episode_seed"),
                "start_pose": [round(float(v), 6) for v in row["start_pose"]],
            }
            break
    return out


def write_test_episodes(*, run_dir: Path, rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Write ``test_episodes.json`` (atomically) and return its content."""
    episodes = test_episodes(rows)
    atomic_write_text(path=Path(run_dir) / TEST_EPISODES_FILE, text=json.dumps(episodes, indent=1, sort_keys=True))
    return episodes
