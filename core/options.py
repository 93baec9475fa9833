"""Plugin options: check YAML ``options:`` against a plugin class's keyword-only constructor.

A plugin's constructor signature *is* its options schema (docs/contracts.md): each keyword-only
argument is one option, its annotation the type, its default the default. An annotation may carry
an :class:`Opt` with a one-line doc and a range::

    def __init__(self, *, scale: Annotated[float, Opt("reward scale", ge=0)] = 0.1): ...

This module reads the signature with :mod:`inspect`, rejects unknown option names with a
did-you-mean, reports missing required options, type-checks values against the annotations with
pydantic's ``TypeAdapter`` (lax mode, so a YAML list fills a ``tuple[float, float]``) and checks
the :class:`Opt` ranges and choices; every error is a ``ConfigError`` that starts with the
caller's ``where`` (file and key path) and names the plugin, the option and what is allowed.
:func:`describe_options` lists the options for ``explore info``.
"""

from __future__ import annotations

import inspect
import math
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from core.errors import ConfigError
from core.yamlio import brief

# Constructor arguments the framework fills in itself, per plugin kind: a user must not set them
# under ``options:`` and their absence there is not an error.
FRAMEWORK_ARGUMENTS: dict[str, frozenset[str]] = {
    "backend": frozenset({"camera", "motion"}),
}


@dataclass(frozen=True)
class Opt:
    """Metadata of one option, used inside ``Annotated[type, Opt(...)]``: a one-line ``doc``, an
    inclusive range ``ge``/``le``, an exclusive one ``gt``/``lt``, or a tuple of ``choices``. A
    value of ``None`` (where the type allows it) is not range-checked."""

    doc: str = ""
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    choices: tuple[Any, ...] | None = None

    def allowed(self) -> str:
        """The allowed values in words: ``>= 0``, ``in (0, 1]``, ``one of 'a', 'b'``."""
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        low = f"[{self.ge:g}" if self.ge is not None else f"({self.gt:g}" if self.gt is not None else None
        high = f"{self.le:g}]" if self.le is not None else f"{self.lt:g})" if self.lt is not None else None
        if low and high:
            return f"in {low}, {high}"
        if low:
            return (">= " if low[0] == "[" else "> ") + low[1:]
        if high:
            return ("<= " if high[-1] == "]" else "< ") + high[:-1]
        return "any value"

    def violated(self, value: Any) -> bool:
        if value is None:
            return False
        if self.choices is not None:
            return value not in self.choices
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            return False  # the type check reports non-numbers
        if isinstance(value, float) and math.isnan(value):
            return True
        return (
            (self.ge is not None and value < self.ge)
            or (self.gt is not None and value <= self.gt)
            or (self.le is not None and value > self.le)
            or (self.lt is not None and value >= self.lt)
        )


def option_meta(annotation: Any) -> tuple[Any, Opt | None]:
    """``(type, Opt)`` of an annotation, unwrapping ``Annotated[type, Opt(...)]``."""
    if typing.get_origin(annotation) is typing.Annotated:
        base, *extra = typing.get_args(annotation)
        return base, next((e for e in extra if isinstance(e, Opt)), None)
    return annotation, None


def _did_you_mean(name: str, choices: Iterable[str]) -> str:
    from core.config import did_you_mean

    return did_you_mean(name, tuple(choices))


def _type_hints(cls: type) -> dict[str, Any]:
    try:
        return typing.get_type_hints(cls.__init__, include_extras=True)  # type: ignore[misc]
    except Exception:  # annotations naming TYPE_CHECKING-only types: skip type checks, keep names
        return {}


def _describe(annotation: Any) -> str:
    annotation, _ = option_meta(annotation)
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
    params = [] if cls.__init__ is object.__init__ else list(inspect.signature(cls.__init__).parameters.values())[1:]  # type: ignore[misc]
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
        if name not in hints:
            checked[name] = value
            continue
        base, meta = option_meta(hints[name])
        value = _check_type(base, value, f"{where}.{name}")
        if meta is not None and meta.violated(value):
            raise ConfigError(
                f"{where}.{name}: option {name!r} of {kind} '{plugin_id}' must be {meta.allowed()} "
                f"({_describe(base)}), got {value!r}"
            )
        checked[name] = value
    return checked


def describe_options(cls: type, *, kind: str, injected: Iterable[str] = ()) -> list[dict[str, Any]]:
    """One row per option of ``cls``: ``name``, ``type``, ``default`` (``"required"`` if none),
    ``allowed`` (range or choices in words) and ``doc``; for ``explore info``."""
    hidden = FRAMEWORK_ARGUMENTS.get(kind, frozenset()) | frozenset(injected)
    if cls.__init__ is object.__init__:  # type: ignore[misc]
        return []
    hints = _type_hints(cls)
    rows = []
    for p in list(inspect.signature(cls.__init__).parameters.values())[1:]:  # type: ignore[misc]
        if p.kind not in (inspect.Parameter.KEYWORD_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD) or p.name in hidden:
            continue
        base, meta = option_meta(hints.get(p.name, p.annotation))
        default = "required" if p.default is inspect.Parameter.empty else p.default
        rows.append({
            "name": p.name,
            "type": _describe(base) if base is not inspect.Parameter.empty else "any",
            "default": default if isinstance(default, (str, int, float, bool, type(None))) else repr(default),
            "allowed": meta.allowed() if meta is not None else "",
            "doc": meta.doc if meta is not None else "",
        })  # fmt: skip
    return rows
