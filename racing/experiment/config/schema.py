"""A small typed schema for nested TOML tables, with one-line errors.

A preset is checked against a tree of :class:`ValueRule` objects. Every problem
raises :class:`PresetError` with one line that names the source (file or
``--set`` argument), the dotted key, and, for an unknown key or choice, the
closest valid name (``difflib``). Specs for the option dataclasses of the
simulator and the learners (``CameraConfig``, ``PPOConfig``, ...) are derived
from their type hints, so a new field there is a valid preset key at once.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any

from racing.errors import RacingError


class PresetError(RacingError):
    """A bad preset or override; the message is one line."""


def closest(word: str, options: Sequence[str]) -> str | None:
    """The option most like ``word``, or None when nothing is close.

    A dotted key is matched on its last part first, among the keys of its own
    table (``learner.learning_rate`` -> ``learner.lr``, not ``learner.name``):
    words share a prefix there more often than letters; then on the whole key.
    """
    opts = list(options)
    if "." in word:
        head, _, last = word.rpartition(".")
        same = {o.rpartition(".")[2]: o for o in opts if o.rpartition(".")[0] == head}
        hit = _closest_word(last, list(same))
        if hit is not None:
            return same[hit]
    hits = difflib.get_close_matches(word, opts, n=1, cutoff=0.5)
    return hits[0] if hits else None


def _closest_word(word: str, options: Sequence[str]) -> str | None:
    """difflib's closest, else an option that is a prefix or an abbreviation of ``word``
    (``lr`` for ``learning_rate``: the initials of its parts)."""
    hits = difflib.get_close_matches(word, list(options), n=1, cutoff=0.5)
    if hits:
        return hits[0]
    parts = [p for p in word.split("_") if p]
    initials = "".join(p[0] for p in parts)
    for o in options:
        if len(o) >= 2 and (o == initials or word.startswith(o + "_") or o.startswith(word)):
            return o
    return None


def suggestion(word: str, options: Sequence[str]) -> str:
    """'; did you mean X?' or '; valid: a, b, c' for an error message."""
    best = closest(word, options)
    if best is not None:
        return f"; did you mean {best!r}?"
    return f"; valid: {', '.join(sorted(options))}" if options else ""


def describe_value(value: Any) -> str:
    """A value's TOML type and short repr, for error messages ("integer 3", "string 'x'")."""
    type_name = {bool: "boolean", int: "integer", float: "float", str: "string"}.get(type(value))
    if type_name is None:
        type_name = (
            "table"
            if isinstance(value, Mapping)
            else "array"
            if isinstance(value, list)
            else type(value).__name__
        )
    text = repr(value)
    return f"{type_name} {text if len(text) <= 40 else text[:37] + '...'}"


class ValueRule:
    """Checks one value; returns it normalised (ints accepted as floats, ...)."""

    name = "value"

    def check(self, value: Any, key: str, source: str) -> Any:
        """The value checked and normalised (ints to floats); raises PresetError naming ``key``."""
        raise NotImplementedError

    def fail(self, value: Any, key: str, source: str) -> PresetError:
        """The error "``source``: ``key`` must be <this rule's name>, got <value>"."""
        return PresetError(f"{source}: {key} must be {self.name}, got {describe_value(value)}")


class Scalar(ValueRule):
    """int, float, bool or str (a bool is never an int here, an int is a valid float)."""

    def __init__(self, python_type: type) -> None:
        self.python_type = python_type
        self.name = {int: "an integer", float: "a number", bool: "true or false", str: "a string"}[
            python_type
        ]

    def check(self, value: Any, key: str, source: str) -> Any:
        """Accept the exact type (bool is not an int here); ints pass as floats."""
        if (
            self.python_type is float
            and isinstance(value, int | float)
            and not isinstance(value, bool)
        ):
            if not math.isfinite(value):
                raise PresetError(f"{source}: {key} must be a finite number, got {value}")
            return float(value)
        if self.python_type is int and isinstance(value, int) and not isinstance(value, bool):
            return value
        if self.python_type in (bool, str) and isinstance(value, self.python_type):
            return value
        raise self.fail(value, key, source)


class Bounded(ValueRule):
    """A number within bounds (``low_open``: strictly above ``low``)."""

    def __init__(
        self,
        inner: Scalar,
        low: float | None = None,
        high: float | None = None,
        low_open: bool = False,
    ) -> None:
        self.inner = inner
        self.low, self.high, self.low_open = low, high, low_open
        parts = []
        if low is not None:
            parts.append(f"{'>' if low_open else '>='} {low:g}")
        if high is not None:
            parts.append(f"<= {high:g}")
        self.bounds = " and ".join(parts)
        self.name = f"{inner.name} {self.bounds}".strip()

    def check(self, value: Any, key: str, source: str) -> Any:
        out = self.inner.check(value, key, source)
        lo, hi = self.low, self.high
        if (lo is not None and (out <= lo if self.low_open else out < lo)) or (
            hi is not None and out > hi
        ):
            raise PresetError(f"{source}: {key} must be {self.bounds}, got {out!r}")
        return out


class Choice(ValueRule):
    """One of a few strings; ``aliases`` maps older names to the option they became."""

    def __init__(self, options: Sequence[str], aliases: Mapping[str, str] | None = None) -> None:
        self.options = tuple(options)
        self.aliases = dict(aliases or {})
        self.name = "one of " + ", ".join(repr(o) for o in self.options)

    def check(self, value: Any, key: str, source: str) -> Any:
        """Accept one of the options (an alias as its option); a near miss is suggested."""
        if not isinstance(value, str):
            raise self.fail(value, key, source)
        value = self.aliases.get(value, value)
        if value not in self.options:
            raise PresetError(
                f"{source}: {key} = {value!r} is not valid{suggestion(value, self.options)}"
            )
        return value


class ListOf(ValueRule):
    """An array of items of one rule, optionally of a fixed length."""

    def __init__(self, item: ValueRule, length: int | None = None) -> None:
        self.item = item
        self.length = length
        size = f"{length} " if length is not None else ""
        self.name = f"an array of {size}{item.name.removeprefix('an ').removeprefix('a ')}s"

    def check(self, value: Any, key: str, source: str) -> Any:
        """Check each entry (and the length, when fixed); tuples come back as lists."""
        if not isinstance(value, list | tuple):
            raise self.fail(value, key, source)
        if self.length is not None and len(value) != self.length:
            raise PresetError(
                f"{source}: {key} needs {self.length} entries, got {len(value)}: {list(value)!r}"
            )
        return [self.item.check(v, f"{key}[{i}]", source) for i, v in enumerate(value)]


class TupleOf(ValueRule):
    """A fixed-length array with one rule per position."""

    def __init__(self, items: Sequence[ValueRule]) -> None:
        self.items = tuple(items)
        self.name = "an array [" + ", ".join(i.name for i in self.items) + "]"

    def check(self, value: Any, key: str, source: str) -> Any:
        """Check a fixed-length array entry by entry, each against its own rule."""
        if not isinstance(value, list | tuple) or len(value) != len(self.items):
            raise self.fail(value, key, source)
        return [
            s.check(v, f"{key}[{i}]", source)
            for i, (s, v) in enumerate(zip(self.items, value, strict=True))
        ]


class AnyOf(ValueRule):
    """The first of several rules that accepts the value."""

    def __init__(self, *options: ValueRule) -> None:
        self.options = options
        self.name = " or ".join(o.name for o in options)

    def check(self, value: Any, key: str, source: str) -> Any:
        """The first option that accepts the value; a table is checked as one, for its errors."""
        for opt in self.options:
            # A table's own key errors are more useful than "must be a or b".
            if isinstance(opt, Table) and isinstance(value, Mapping):
                return opt.check(value, key, source)
            try:
                return opt.check(value, key, source)
            except PresetError:
                continue
        raise self.fail(value, key, source)


class Table(ValueRule):
    """A table with known keys; an unknown key names the closest valid one. ``aliases``
    maps older keys to the key they became (the value comes back under the new key)."""

    name = "a table"

    def __init__(
        self,
        fields: Mapping[str, ValueRule],
        doc: Mapping[str, str] | None = None,
        aliases: Mapping[str, str] | None = None,
    ) -> None:
        self.fields = dict(fields)
        self.doc = dict(doc or {})
        self.aliases = dict(aliases or {})

    def check(self, value: Any, key: str, source: str) -> Any:
        """Check each key against its field's rule; an unknown key errs, with a suggestion."""
        if not isinstance(value, Mapping):
            raise self.fail(value, key, source)
        out: dict[str, Any] = {}
        prefix = f"{key}." if key else ""
        for given, v in value.items():
            k = self.aliases.get(given) or given
            if k != given and k in value:
                raise PresetError(
                    f"{source}: {prefix + given} is the older name of {prefix + k}: give {k} only"
                )
            if k not in self.fields:
                valid = [f"{prefix}{f}" for f in self.fields]
                raise PresetError(
                    f"{source}: unknown key {prefix + k!r}{suggestion(prefix + k, valid)}"
                )
            out[k] = self.fields[k].check(v, prefix + k, source)
        return out


class AnyValue(ValueRule):
    """Anything TOML can hold (checked later by the option's own code)."""

    name = "a value"

    def check(self, value: Any, key: str, source: str) -> Any:
        """Accept anything unchanged (checked later by the code that uses it)."""
        return value


class MapOf(ValueRule):
    """A table with free keys and values of one rule."""

    def __init__(self, value: ValueRule) -> None:
        self.value = value
        self.name = "a table"

    def check(self, value: Any, key: str, source: str) -> Any:
        """Check every value of a table with arbitrary keys against one rule."""
        if not isinstance(value, Mapping):
            raise self.fail(value, key, source)
        return {str(k): self.value.check(v, f"{key}.{k}", source) for k, v in value.items()}


def rule_for_hint(hint: Any) -> ValueRule:
    """The rule of a value whose Python type hint is ``hint`` (a TypeError when none fits)."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is Any:
        return AnyValue()
    if origin in (dict, Mapping):
        return MapOf(rule_for_hint(args[1]) if args else AnyValue())
    if hint in (int, float, bool, str):
        return Scalar(hint)
    if origin is typing.Literal:
        return Choice([str(a) for a in args])
    if origin in (typing.Union, types.UnionType):
        real = [a for a in args if a is not type(None)]
        rules = [rule_for_hint(a) for a in real]
        return rules[0] if len(rules) == 1 else AnyOf(*rules)
    if origin in (tuple, list, Sequence):
        if (len(args) == 2 and args[1] is Ellipsis) or origin is not tuple:
            return ListOf(rule_for_hint(args[0]))
        if len(set(args)) == 1:
            return ListOf(rule_for_hint(args[0]), length=len(args))
        return TupleOf([rule_for_hint(a) for a in args])
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return dataclass_table(hint)
    raise TypeError(f"no preset rule for type {hint!r}")


def dataclass_table(
    cls: type, exclude: Sequence[str] = (), aliases: Mapping[str, str] | None = None
) -> Table:
    """A Table whose keys are the fields of dataclass ``cls`` (typed from its hints);
    ``aliases``: older keys still read, as the field each became."""
    hints = typing.get_type_hints(cls)
    return Table(
        {
            f.name: rule_for_hint(hints[f.name])
            for f in dataclasses.fields(cls)
            if f.name not in exclude
        },
        aliases=aliases,
    )


#: The largest seed a run takes: torch, NumPy, gymnasium and PyBullet all accept
#: 32-bit seeds; some overflow on larger ones (``2**80``: "Overflow when unpacking").
SEED_MAX = 2**32 - 1


def check_seed(seed: int | None, flag: str) -> None:
    """A seed option (``--seed``) in [0, SEED_MAX], or one line naming the option."""
    if seed is not None and not 0 <= seed <= SEED_MAX:
        raise PresetError(f"{flag} must lie in [0, {SEED_MAX}] (2**32 - 1), got {seed}")
