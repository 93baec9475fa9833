"""Skill scores of the paper's radar charts (Sec. 5.1): how far each method gets from
``random-actions`` towards the best oracle, per skill.

    skill = (method - random) / (oracle - random)

with one metric per skill (docs/method.md, "Radar skill charts"): mapping ``area_visited_m2``,
navigation ``pointnav_spl``, object discovery ``objects_visited``, localization
``view_localization_psr_1m``, reconstruction ``reconstruction_precision_at_2``. ``random`` is the
method whose policy is ``random-actions``; ``oracle`` the best of the methods whose policy is an
``oracle-*`` on that metric. Values are the run's means over seeds at the largest interval step
every needed method reached. A skill is left out (with the reason) when the run lacks its metric,
a random or an oracle method, or when the oracle does not beat random (the ratio would be
meaningless). Scores are not clipped: a method beyond the oracle scores > 1, below random < 0.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from core.results import SummaryRow

SKILLS: tuple[tuple[str, str], ...] = (
    ("mapping", "area_visited_m2"),
    ("navigation", "pointnav_spl"),
    ("object discovery", "objects_visited"),
    ("localization", "view_localization_psr_1m"),
    ("reconstruction", "reconstruction_precision_at_2"),
)
RANDOM_POLICY = "random-actions"
ORACLE_PREFIX = "oracle-"


@dataclass(frozen=True)
class SkillTable:
    """Skill scores per method (``scores[method][skill]``), the step each skill was read at, the
    oracle method that set each skill's top, and why any skill of ``SKILLS`` is missing."""

    scores: dict[str, dict[str, float]]
    steps: dict[str, int]
    oracle_of: dict[str, str]
    missing: dict[str, str]
    random_method: str | None

    @property
    def skills(self) -> list[str]:
        return [name for name, _ in SKILLS if name in self.steps]


def method_policies(rows: Iterable[dict[str, Any]]) -> dict[str, str]:
    """``{method: policy id}`` as recorded in the episode rows (``plugins.policy.id``); the NRC's
    ground-truth-occupancy twins (``<name>@gt-occupancy``) are another condition, not methods."""
    from core.protocol import GT_SUFFIX

    out: dict[str, str] = {}
    for row in rows:
        policy = ((row.get("plugins") or {}).get("policy") or {}).get("id")
        if policy and row.get("method") is not None and not str(row["method"]).endswith(GT_SUFFIX):
            out.setdefault(str(row["method"]), str(policy))
    return out


def skill_scores(
    *, summary: Sequence[SummaryRow], policies: dict[str, str], method_order: Sequence[str] | None = None
) -> SkillTable:
    """The radar's skill table for a run summary (see the module docstring)."""
    randoms = [m for m, p in policies.items() if p == RANDOM_POLICY]
    oracles = [m for m, p in policies.items() if p.startswith(ORACLE_PREFIX)]
    others = [m for m in dict.fromkeys(r.method for r in summary) if m in policies and m not in randoms + oracles]
    if method_order:
        others = [m for m in method_order if m in others] + [m for m in others if m not in method_order]
    mean = {(r.method, r.metric, r.step): r.mean for r in summary}
    scores: dict[str, dict[str, float]] = {m: {} for m in [*oracles, *others]}
    steps: dict[str, int] = {}
    oracle_of: dict[str, str] = {}
    missing: dict[str, str] = {}
    random = randoms[0] if randoms else None
    for skill, metric in SKILLS:
        present = {r.method for r in summary if r.metric == metric}
        if not present:
            missing[skill] = f"no method reports {metric}"
            continue
        if random is None or random not in present:
            missing[skill] = f"no '{RANDOM_POLICY}' method reports {metric}"
            continue
        have_oracles = [o for o in oracles if o in present]
        if not have_oracles:
            missing[skill] = f"no oracle method reports {metric}"
            continue
        step = _common_step(summary=summary, metric=metric, methods=[random, *have_oracles])
        if step is None:
            missing[skill] = f"random and oracle methods share no interval step for {metric}"
            continue
        low = mean[(random, metric, step)]
        best = max(have_oracles, key=lambda o: mean.get((o, metric, step), float("-inf")))
        top = mean[(best, metric, step)]
        if not top > low:
            missing[skill] = f"the best oracle ({best}: {top:.4g}) does not beat random ({low:.4g}) on {metric}"
            continue
        steps[skill], oracle_of[skill] = step, best
        for method in scores:
            value = mean.get((method, metric, step))
            if value is not None:
                scores[method][skill] = (value - low) / (top - low)
    return SkillTable(
        scores={m: s for m, s in scores.items() if s},
        steps=steps,
        oracle_of=oracle_of,
        missing=missing,
        random_method=random,
    )


def _common_step(*, summary: Sequence[SummaryRow], metric: str, methods: Sequence[str]) -> int | None:
    common: set[int] | None = None
    for method in methods:
        mine = {r.step for r in summary if r.metric == metric and r.method == method}
        common = mine if common is None else common & mine
    return max(common) if common else None
