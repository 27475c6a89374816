"""Errors in what a user gave lfud, and the type check of a plugin's options.

An :class:`LfudError` means the input is wrong, not the code: a setting out of range, a dataset
without the lfud schema, an output folder that must not be replaced. Its message names the file,
the field or the setting and says what was expected, so the command-line apps print just that
message (``lfud-learn: error: ...``) instead of a traceback; ``HYDRA_FULL_ERROR=1`` shows the
traceback too. Each class also derives from the built-in exception that fits (``ValueError``,
``FileExistsError``, ...), so ``except ValueError`` keeps working for library callers.
"""

from __future__ import annotations

import difflib
import inspect
import numbers
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from typing import Any


class LfudError(Exception):
    """Something the user gave lfud is wrong; the message says what, where, and what was expected."""


class ConfigError(LfudError, ValueError):
    """A setting (a constructor argument, a Hydra config value) has the wrong type or is out of range."""


class InputError(LfudError, ValueError):
    """A file or data set the user gave cannot be used: the message names the file and the field."""


class OutputExistsError(LfudError, FileExistsError):
    """An output path exists and may not be replaced."""


class OutputError(LfudError, OSError):
    """An output cannot be written where asked (a read-only folder, a file where a folder must be)."""


class InputNotFoundError(LfudError, FileNotFoundError):
    """An input path the user named does not exist or lacks a file it needs."""


def user_error_in(err: BaseException) -> LfudError | None:
    """``err`` itself or the first :class:`LfudError` it was raised from (``hydra.utils.instantiate``
    wraps a constructor's exception in its own); None if there is none."""
    seen: set[int] = set()
    current: BaseException | None = err
    while current is not None and id(current) not in seen:
        if isinstance(current, LfudError):
            return current
        seen.add(id(current))
        # ``raise ... from e`` sets the cause; an error raised while handling one keeps it as context unless ``from None``
        current = current.__cause__ or (None if current.__suppress_context__ else current.__context__)
    return None


def check_params(plugin: Any) -> None:
    """Call the plugin's optional ``check_params()`` (options checked without data, raising a ConfigError)."""
    check = getattr(plugin, "check_params", None)
    if callable(check):
        check()


#: an option's rule: a test of its value, and what the value must be (``"<option> <what>, got <value>"``)
Rule = tuple[Callable[[Any], bool], str]


def check_rules(rules: Mapping[str, Rule], **values: Any) -> None:
    """Check each of ``values`` that ``rules`` has a rule for, in the order given (a segmenter's
    ``constraints``, replay's ``ARGUMENT_RULES``).

    Raises:
        ConfigError: ``<option> <what it must be>, got <value>`` for the first that breaks its rule
            (a value the test cannot even compare, such as a string for a number, breaks it too).
    """
    for name, value in values.items():
        if name not in rules:
            continue
        test, what = rules[name]
        try:
            good = bool(test(value))
        except (TypeError, ValueError):
            good = False
        if not good:
            raise ConfigError(f"{name} {what}, got {value!r}")


# --------------------------------------------------------------------------- option types

#: what each simple annotation accepts, and how a message names it
_KINDS: dict[type, str] = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}


def check_option_types(target: Any, options: Mapping[str, Any], prefix: str) -> None:
    """Check ``options`` (constructor arguments from a config) against ``target``'s annotations.

    An argument annotated (or defaulting to) ``bool``, ``int``, ``float`` or ``str``, or an
    ``Optional`` of one, must get a value of that type: an int passes for a float, a bool for
    nothing but a bool. Other annotations (lists, mappings, unions) are left to ``target``.
    Names in messages are ``<prefix>.<argument>``. An option ``target`` does not take (and it takes
    no ``**kwargs``) is an error too, with the closest option name as a suggestion.

    Raises:
        ConfigError: naming the first unknown option, or the first whose value has the wrong type.
    """
    try:
        params = inspect.signature(target).parameters
    except (TypeError, ValueError):  # builtins and C extensions may have no signature
        return
    try:
        hints = typing.get_type_hints(target.__init__ if inspect.isclass(target) else target)
    except Exception:  # noqa: BLE001 - an annotation that does not evaluate: fall back to the defaults
        hints = {}
    takes_any = any(p.kind == p.VAR_KEYWORD for p in params.values())
    for name, value in options.items():
        param = params.get(name)
        if param is None:
            if not takes_any:  # ``+segmenter.kapa=5`` passes Hydra's own check; the constructor would raise a TypeError
                known = [n for n, p in params.items() if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
                raise unknown_option(prefix, name, known, getattr(target, "__qualname__", target))
            continue
        kind, optional = _simple_kind(hints.get(name), param.default)
        if kind is None or (value is None and optional):
            continue
        if not _is_kind(value, kind):
            raise ConfigError(f"{prefix}.{name} must be {_KINDS[kind]}{' or null' if optional else ''}, got {value!r}")


def unknown_option(prefix: str, name: str, known: Sequence[str], owner: Any) -> ConfigError:
    """``<prefix>.<name> is not an option of <owner>; did you mean <prefix>.<closest>?`` (or its options, if none is close)."""
    dotted = f"{prefix}.{{}}" if prefix else "{}"
    close = difflib.get_close_matches(name, list(known), n=1)
    hint = f"did you mean {dotted.format(close[0])}?" if close else f"its options: {', '.join(known)}"
    return ConfigError(f"{dotted.format(name)} is not an option of {owner}; {hint}")


def _simple_kind(annotation: Any, default: Any) -> tuple[type | None, bool]:
    """(one of the :data:`_KINDS` or None, whether None is allowed too)."""
    if annotation is not None:
        args = typing.get_args(annotation)
        if typing.get_origin(annotation) in (typing.Union, types.UnionType):
            rest = [a for a in args if a is not type(None)]
            if len(rest) == 1 and rest[0] in _KINDS:
                return rest[0], len(rest) < len(args)
            return None, True
        return (annotation if annotation in _KINDS else None), default is None
    if default is inspect.Parameter.empty or default is None:
        return None, True
    if type(default) is int:  # unannotated ``x=1`` is as often meant as a number as an integer
        return float, False
    return (type(default) if type(default) in _KINDS else None), False


def _is_kind(value: Any, kind: type) -> bool:
    if kind is bool:
        return isinstance(value, bool)
    if isinstance(value, bool):
        return False
    if kind is int:
        return isinstance(value, numbers.Integral)
    if kind is float:
        return isinstance(value, numbers.Real)
    return isinstance(value, kind)
