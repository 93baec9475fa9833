"""File names derived from user text (method names, scene ids, metric ids), injective and contained.

A method name becomes a checkpoint folder and part of figure names; an experiment name becomes
the default run folder. Cleaning such text to ``[A-Za-z0-9_.-]`` alone is not injective
(``"ppo a"`` and ``"ppo_a"`` would share one checkpoint folder, and two emoji names one figure)
and ``..`` would climb out of the runs folder. :func:`safe_component` keeps text that is already a
safe, ordinary file name as it is and otherwise appends a short digest of the original text, so
different texts never share a path; :func:`inside` refuses a derived path that leaves its root.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

from core.errors import ConfigError

_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")
_MAX_STEM = 80


def _is_plain(text: str) -> bool:
    return bool(text) and not _UNSAFE.search(text) and text.strip("._-") == text and len(text) <= _MAX_STEM


def safe_component(text: str) -> str:
    """One path component for ``text``: ``text`` itself if it is a plain file name (letters,
    digits, ``_.-``, not starting or ending with ``._-``, at most 80 characters); otherwise its
    cleaned form plus ``-`` and 8 hex digits of its BLAKE2b digest (a plain name never ends so
    only by chance of a collision of 32 bits between a plain and a cleaned name)."""
    if _is_plain(text):
        return text
    cleaned = _UNSAFE.sub("_", text).strip("._-")[:_MAX_STEM] or "x"
    digest = hashlib.blake2b(text.encode("utf-8"), digest_size=4).hexdigest()
    return f"{cleaned}-{digest}"


def inside(root: Path, path: Path, *, what: str) -> Path:
    """``path`` resolved, or ConfigError if it is not inside ``root``."""
    root_r, path_r = Path(root).resolve(), Path(path).resolve()
    if path_r != root_r and root_r not in path_r.parents:
        raise ConfigError(f"{what}: {path} would be outside {root_r}; derived paths stay inside their folder")
    return path_r


def check_distinct(names: dict[str, str], *, what: str) -> None:
    """ConfigError if two texts (``key path -> text``) map to one path component."""
    seen: dict[str, str] = {}
    for key, text in names.items():
        component = safe_component(text)
        if component.lower() in seen:  # case-insensitive file systems too
            raise ConfigError(
                f"{key}: {text!r} and {seen[component]} share the {what} {component!r}; rename one of them"
            )
        seen[component.lower()] = f"{key} ({text!r})"
