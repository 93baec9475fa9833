"""``explore report RUN_DIR``: re-render a run folder's tables and curves from its episode log.

The episode log is the source of truth; ``render_report`` recomputes ``summary.csv`` and
``summary.md`` from it (so a report works on a partial or resumed run) and draws one
metric-vs-T_exp plot per metric (mean +- std bands over seeds) into ``figures/``. The CLI then
prints ``summary.md``.
"""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from core.errors import ConfigError
from core.figures import save_metric_curves
from core.results import CONFIG_FILE, EPISODES_FILE, FIGURES_DIR, EpisodeLog, summarise, write_summary


def _method_order(run_dir: Path) -> list[str] | None:
    path = run_dir / CONFIG_FILE
    if not path.is_file():
        return None
    try:
        config = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except yaml.YAMLError:
        return None  # the order is cosmetic; an unreadable config must not block the report
    return [m.get("name") for m in config.get("methods", []) if isinstance(m, dict)] or None


def render_report(run_dir: Path) -> None:
    """Rewrite ``summary.csv``/``summary.md`` and ``figures/curve-<metric>.png`` of ``run_dir``."""
    run_dir = Path(run_dir)
    log = run_dir / EPISODES_FILE
    if not log.is_file():
        raise ConfigError(f"{run_dir}: no {EPISODES_FILE} here; expected a run folder written by `explore run`")
    rows = EpisodeLog(path=log).read()
    order = _method_order(run_dir)
    write_summary(run_dir=run_dir, rows=rows, method_order=order)
    summary, _ = summarise(rows=rows)
    for metric in dict.fromkeys(r.metric for r in summary):
        name = re.sub(r"[^A-Za-z0-9_.-]+", "_", metric)
        save_metric_curves(
            path=run_dir / FIGURES_DIR / f"curve-{name}.png", summary=summary, metric=metric, method_order=order
        )
