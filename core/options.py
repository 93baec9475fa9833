"""Plugin options: check YAML ``options:`` against a plugin class's keyword-only constructor.

A plugin's constructor signature *is* its options schema (docs/contracts.md). This module reads
that signature with :mod:`inspect`, rejects unknown option names with a did-you-mean, reports
missing required options, and type-checks values against the annotations with pydantic's
``TypeAdapter`` (lax mode, so a YAML list fills a ``tuple[float, float]``), translating its errors
into ``ConfigError`` messages that start with the caller's ``where`` (file and key path).
"""

from __future__ import annotations

import inspect
import typing
from collections.abc import Iterable, Mapping
from typing import Any

from core.errors import ConfigError
from core.yamlio import brief

# Constructor arguments the framework fills in itself, per plugin kind: a user must not set them
# under ``options:`` and their absence there is not an error.
FRAMEWORK_ARGUMENTS: dict[str, frozenset[str]] = {
    "backend": frozenset({"camera", "motion"}),
}


def _did_you_mean(name: str, choices: Iterable[str]) -> str:
    from core.config import did_you_mean

    return did_you_mean(name, tuple(choices))


def _type_hints(cls: type) -> dict[str, Any]:
    try:
        return typing.get_type_hints(cls.__init__)
    except Exception:  # annotations naming TYPE_CHECKING-only types: skip type checks, keep names
        return {}


def _describe(annotation: Any) -> str:
    text = getattr(annotation, "__name__", None) if not typing.get_args(annotation) else None
    return text or str(annotation).replace("typing.", "")


def _check_type(annotation: Any, value: Any, where: str) -> Any:
    """Validate one value; return it converted (e.g. list -> tuple) or raise ConfigError."""
    import pydantic

    try:
        adapter = pydantic.TypeAdapter(annotation)
    except Exception:  # a type pydantic cannot build a schema for (numpy arrays...): accept as is
        return value
    got = "null" if value is None else type(value).__name__
    try:
        result = adapter.validate_python(value)
    except pydantic.ValidationError as exc:
        detail = exc.errors()[0].get("msg", "invalid value")
        raise ConfigError(f"{where}: expected {_describe(annotation)}, got {got} {brief(value)} ({detail})") from None
    # Lax mode would turn "3" into 3 and true into 1: in a YAML file those are mistakes, not data.
    if (
        isinstance(value, str)
        and isinstance(result, (bool, int, float))
        or (isinstance(value, bool) and not isinstance(result, bool))
    ):
        raise ConfigError(f"{where}: expected {_describe(annotation)}, got {got} {brief(value)}")
    return result


def validate_options(
    cls: type,
    *,
    kind: str,
    options: Mapping[str, Any],
    where: str,
    injected: Iterable[str] = (),
) -> dict[str, Any]:
    """Check ``options`` against ``cls.__init__``; return them type-converted.

    ``injected`` names constructor arguments the caller supplies itself (beyond
    :data:`FRAMEWORK_ARGUMENTS`), which are then neither allowed in nor required from ``options``.
    """
    plugin_id = getattr(cls, "id", cls.__name__)
    hidden = FRAMEWORK_ARGUMENTS.get(kind, frozenset()) | frozenset(injected)
    # object.__init__ reads as (*args, **kwargs) but accepts nothing: a class without its own
    # constructor has no options.
    params = [] if cls.__init__ is object.__init__ else list(inspect.signature(cls.__init__).parameters.values())[1:]
    named = {
        p.name: p for p in params if p.kind in (inspect.Parameter.KEYWORD_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    }
    takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params)
    settable = [n for n in named if n not in hidden]
    listing = ", ".join(settable) if settable else "none"
    for name in options:
        if name in hidden:
            raise ConfigError(f"{where}.{name}: option of {kind} '{plugin_id}' is set by ExploreBench, not in options")
        if name not in named and not takes_any:
            raise ConfigError(
                f"{where}.{name}: unknown option for {kind} '{plugin_id}'{_did_you_mean(name, settable)}"
                f" (its options: {listing})"
            )
    missing = [n for n in settable if named[n].default is inspect.Parameter.empty and n not in options]
    if missing:
        raise ConfigError(
            f"{where}: {kind} '{plugin_id}' needs option(s) {', '.join(repr(m) for m in missing)}"
            f" (its options: {listing})"
        )
    hints = _type_hints(cls)
    checked: dict[str, Any] = {}
    for name, value in options.items():
        checked[name] = _check_type(hints[name], value, f"{where}.{name}") if name in hints else value
    return checked
