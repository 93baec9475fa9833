"""The ``explore_conformance`` pytest plugin (pytest11 entry point of explore-bench).

It makes ``from core.testing import parametrize_with_checks`` work in any project that has
ExploreBench installed and adds a ``--explore-check-verbose`` flag; the checks themselves live in
``core.testing.checks`` so ``explore check`` can run them without pytest.
"""

from __future__ import annotations

import pytest


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("explore", "ExploreBench conformance checks")
    group.addoption(
        "--explore-check-verbose",
        action="store_true",
        default=False,
        help="print each ExploreBench conformance check's detail message on success too",
    )
