"""What a finished ``explore run`` tells its user: how many episodes failed, and with what.

The runner records an episode that raises as a row with an ``error`` and goes on, so one bad
episode never stops a run. That is only safe if the run then *says* it failed: this module reads
the episode log back and groups the failed episodes by the first line of their error, so the CLI
can print each distinct error once on stderr (with the episodes it hit) and exit 1. An episode
whose latest attempt lacks a reading at some interval step counts as failed too: its numbers
would silently be missing from the means.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from core.results import EPISODES_FILE, EpisodeKey, EpisodeLog, attempt_is_complete, latest_attempts

MAX_EPISODES_LISTED = 4  # per error; the rest are counted


@dataclass
class RunOutcome:
    """Finished and failed episodes of a run; ``errors`` maps an error's first line to the
    episodes whose latest attempt ended with it."""

    finished: int = 0
    errors: dict[str, list[EpisodeKey]] = field(default_factory=dict)

    @property
    def failed(self) -> int:
        return sum(len(keys) for keys in self.errors.values())

    def describe(self, *, log_path: Path) -> str:
        """The stderr report: each distinct error once, the episodes it hit, where the rest is."""
        total = self.finished + self.failed
        n = len(self.errors)
        lines = [f"{self.failed} of {total} episode(s) failed ({n} distinct error{'s' if n != 1 else ''}):"]
        for error, keys in sorted(self.errors.items(), key=lambda item: -len(item[1])):
            shown = ", ".join(_episode_name(k) for k in keys[:MAX_EPISODES_LISTED])
            more = f" and {len(keys) - MAX_EPISODES_LISTED} more" if len(keys) > MAX_EPISODES_LISTED else ""
            lines.append(f"  {error}")
            lines.append(f"    in {len(keys)} episode(s): {shown}{more}")
        lines.append(
            f"Full errors (with the end of each traceback) are the 'error' fields of {log_path}; "
            "`explore run --allow-partial` exits 0 when some episodes finished."
        )
        return "\n".join(lines)


def _episode_name(key: EpisodeKey) -> str:
    method, scene, seed, episode = key
    return f"{method} on {scene} (seed {seed}, episode {episode})"


def first_line(error: Any) -> str:
    text = str(error).strip()
    line = text.splitlines()[0] if text else "unknown error"
    return line if len(line) <= 300 else line[:297] + "..."


def run_outcome(
    rows: Iterable[dict[str, Any]], *, interval_steps: Iterable[int] | None = None, methods: Iterable[str] | None = None
) -> RunOutcome:
    """Group the latest attempt of every episode (of ``methods``, if given) into finished and
    failed-by-error."""
    steps = tuple(interval_steps) if interval_steps is not None else None
    wanted = set(methods) if methods is not None else None
    outcome = RunOutcome()
    for key, attempt in latest_attempts(rows).items():
        if wanted is not None and key[0] not in wanted:
            continue
        if attempt_is_complete(attempt, steps):
            outcome.finished += 1
            continue
        errors = [r["error"] for r in attempt if r.get("error")]
        if errors:
            message = first_line(errors[0])
        else:
            have = sorted(r["step"] for r in attempt if r.get("step") is not None)
            message = f"incomplete episode: readings at steps {have}, expected {list(steps or ())}"
        outcome.errors.setdefault(message, []).append(key)
    return outcome


def run_outcome_of(run_dir: Path, **kwargs: Any) -> RunOutcome:
    return run_outcome(EpisodeLog(path=Path(run_dir) / EPISODES_FILE).read(), **kwargs)
