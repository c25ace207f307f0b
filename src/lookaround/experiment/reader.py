"""A TOML table read into a frozen dataclass, checked against the fields' type hints.

The reader holds no setting of its own: a key is a field of the dataclass, its type is
the field's hint, a key not given keeps the field's default, and the dataclass's own
checks run when it is built. The hints it reads: ``bool``, ``int``, ``float``, ``str``,
an :class:`~enum.Enum` or ``Literal`` of choices, ``X | None``, ``tuple[X, ...]``
(a non-empty array; strings listed once each), ``tuple[X, Y]`` (an array of exactly
those), and nested dataclasses (a sub-table). Every error names the key's path
(``grid.W[2] must be an integer >= 1``); a key that is no field is an error too.

Bounds that a type cannot say come from the field's metadata (:func:`limit`) or, for a
dataclass of another layer, from the caller (``limits=``); a bound on an array bounds
its elements.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any, Literal, get_args, get_origin, get_type_hints

from lookaround.core.errors import InputError

LIMIT = "lookaround.limit"
"""The key of a field's metadata that holds its :class:`Limit`."""


@dataclass(frozen=True)
class Limit:
    """What a value must meet besides its type.

    Attributes:
        minimum: a number must be ``>= minimum``.
        above: a number must be ``> above``.
        choices: a string must be one of these; a callable is asked when the value is
            checked, so that a registry's later entries count.
        describe: how the error describes a fixed-length array (default ``"2 finite
            numbers"``, ``"2 integers"``).
    """

    minimum: float | None = None
    above: float | None = None
    choices: tuple[str, ...] | Callable[[], Iterable[str]] | None = None
    describe: str | None = None

    def bound(self) -> str:
        """``">= 1"``, ``"> 0"`` or ``""``."""
        if self.above is not None:
            return f"> {self.above:g}"
        return "" if self.minimum is None else f">= {self.minimum:g}"

    def admits(self, value: float) -> bool:
        """Whether number ``value`` meets the bound."""
        return (self.minimum is None or value >= self.minimum) and (
            self.above is None or value > self.above
        )

    def allowed(self) -> tuple[str, ...] | None:
        """The choices now (a callable's answer), or None when any string goes."""
        if self.choices is None:
            return None
        return tuple(self.choices() if callable(self.choices) else self.choices)


NO_LIMIT = Limit()


def limit(**bounds: Any) -> dict[str, Limit]:
    """Field metadata carrying a :class:`Limit`:
    ``field(default=1, metadata=limit(minimum=1))``."""
    return {LIMIT: Limit(**bounds)}


def field_limit(field: dataclasses.Field, limits: Mapping[str, Limit] | None = None) -> Limit:
    """The limit of ``field``: the caller's for its name, else its metadata's, else none."""
    if limits and field.name in limits:
        return limits[field.name]
    return field.metadata.get(LIMIT, NO_LIMIT)


def has_default(field: dataclasses.Field) -> bool:
    """Whether ``field`` may be left out (it has a default or a default factory)."""
    return (
        field.default is not dataclasses.MISSING
        or field.default_factory is not dataclasses.MISSING
    )


def default_of(cls: type, name: str) -> Any:
    """The default of field ``name`` of dataclass ``cls`` (its factory's value)."""
    field = {f.name: f for f in dataclasses.fields(cls)}[name]
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return field.default


class Table:
    """A TOML table and its key path; :meth:`done` rejects keys nobody took."""

    def __init__(self, data: Any, path: str) -> None:
        if not isinstance(data, Mapping):
            raise InputError(f"{path or 'the experiment'} must be a table")
        self.data, self.path = data, path
        self.seen: set[str] = set()

    def key(self, name: str) -> str:
        """The path of key ``name`` of this table: ``grid.W``."""
        return f"{self.path}.{name}" if self.path else name

    def take(self, name: str, required: bool = False) -> Any:
        """The raw value of ``name`` (marked as read); ``dataclasses.MISSING`` when it is
        absent, an InputError when it is absent and ``required``."""
        self.seen.add(name)
        if name in self.data:
            return self.data[name]
        if required:
            raise InputError(f"{self.key(name)} is missing")
        return dataclasses.MISSING

    def table(self, name: str, required: bool = True) -> Table:
        """Sub-table ``name`` (an empty one when it is absent and not ``required``)."""
        value = self.take(name, required)
        return Table({} if value is dataclasses.MISSING else value, self.key(name))

    def tables(self, name: str) -> list[Table]:
        """The required, non-empty array of tables ``name``; each one's path ``name[i]``."""
        value = self.take(name, required=True)
        if not isinstance(value, list) or not value:
            raise InputError(f"{self.key(name)} must be a non-empty array of tables")
        return [Table(v, f"{self.key(name)}[{i}]") for i, v in enumerate(value)]

    def value(self, name: str, hint: Any, bounds: Limit = NO_LIMIT, required: bool = False) -> Any:
        """Key ``name`` checked against type ``hint``; ``dataclasses.MISSING`` if absent
        (an InputError if ``required``)."""
        value = self.take(name, required)
        return (
            value if value is dataclasses.MISSING else check(value, hint, self.key(name), bounds)
        )

    def fields(
        self,
        cls: type,
        names: Iterable[str] | None = None,
        skip: Iterable[str] = (),
        keys: Mapping[str, str] | None = None,
        limits: Mapping[str, Limit] | None = None,
    ) -> dict[str, Any]:
        """The fields of dataclass ``cls`` this table gives, checked: ``{field: value}``.

        Args:
            names: only these fields (default: every field ``__init__`` takes).
            skip: fields the file does not set.
            keys: a field's key in the file where it differs from the field's name.
            limits: bounds by field name, before the fields' own metadata.

        A field without a default that the table lacks is an InputError.
        """
        wanted = None if names is None else set(names)
        hints = get_type_hints(cls)
        out = {}
        for field in dataclasses.fields(cls):
            if (
                not field.init
                or field.name in skip
                or (wanted is not None and field.name not in wanted)
            ):
                continue
            key = (keys or {}).get(field.name, field.name)
            value = self.take(key, required=not has_default(field))
            if value is not dataclasses.MISSING:
                out[field.name] = check(
                    value, hints[field.name], self.key(key), field_limit(field, limits)
                )
        return out

    def read(self, cls: type, **options: Any) -> Any:
        """The whole table as dataclass ``cls`` (``options``: those of :meth:`fields`);
        every key must be a field, the dataclass's own checks name this table."""
        given = self.fields(cls, **options)
        self.done()
        return build(cls, given, self.path)

    def rest(self) -> dict[str, Any]:
        """The keys not taken yet (now marked as taken)."""
        rest = {k: v for k, v in self.data.items() if k not in self.seen}
        self.seen.update(rest)
        return rest

    def done(self) -> None:
        """InputError naming the first key nobody took."""
        unknown = [k for k in self.data if k not in self.seen]
        if unknown:
            raise InputError(f"{self.key(unknown[0])} is not a known key")


def build(cls: type, given: Mapping[str, Any], path: str) -> Any:
    """``cls(**given)``; an InputError of its own checks is prefixed by ``path``."""
    try:
        return cls(**given)
    except InputError as error:
        raise InputError(f"{path or 'the experiment'}: {error}") from None


def check(value: Any, hint: Any, key: str, bounds: Limit = NO_LIMIT) -> Any:
    """``value`` (from TOML) as type ``hint``: floats as float, arrays as tuples, enums as
    members, tables as dataclasses; InputError naming ``key`` otherwise."""
    origin, args = get_origin(hint), get_args(hint)
    if origin in (typing.Union, types.UnionType):
        members = [a for a in args if a is not type(None)]
        if len(members) != 1:
            raise TypeError(f"{key}: the reader takes X | None, not {hint}")
        return check(value, members[0], key, bounds)  # TOML has no null: a value is given
    if hint is bool:
        if not isinstance(value, bool):
            raise InputError(f"{key} must be true or false, got {value!r}")
        return value
    if hint is int or hint is float:
        number = not isinstance(value, bool) and isinstance(
            value, int if hint is int else int | float
        )
        if not number or not (hint is int or math.isfinite(value)) or not bounds.admits(value):
            bound = bounds.bound()
            kind = ("an integer" if hint is int else "a number") if bound else hint.__name__
            raise InputError(f"{key} must be {' '.join([kind, bound]).strip()}, got {value!r}")
        return hint(value)
    if hint is str or origin is Literal or (isinstance(hint, type) and issubclass(hint, Enum)):
        return _choice(value, hint, key, bounds)
    if origin is tuple:
        return _array(value, args, key, bounds)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return Table(value, key).read(hint)
    raise TypeError(f"{key}: the reader has no rule for {hint}")


def _choice(value: Any, hint: Any, key: str, bounds: Limit) -> Any:
    """A string, one of the choices of ``bounds``, a ``Literal`` or an Enum's values."""
    choices = bounds.allowed()
    if get_origin(hint) is Literal:
        choices = get_args(hint)
    elif hint is not str:
        choices = tuple(member.value for member in hint)
    if not isinstance(value, str) or (choices is not None and value not in choices):
        wanted = "a string" if choices is None else f"one of {list(choices)}"
        raise InputError(f"{key} must be {wanted}, got {value!r}")
    return value if hint is str or get_origin(hint) is Literal else hint(value)


def _array(value: Any, args: tuple[Any, ...], key: str, bounds: Limit) -> tuple[Any, ...]:
    """``tuple[X, ...]``: a non-empty array, elements named ``key[i]``; ``tuple[X, Y]``:
    exactly those, any fault named as the whole ``key``."""
    if len(args) == 2 and args[1] is Ellipsis:
        if not isinstance(value, list):
            raise InputError(f"{key} must be an array, got {value!r}")
        if not value:
            raise InputError(f"{key} must not be empty")
        items = tuple(check(v, args[0], f"{key}[{i}]", bounds) for i, v in enumerate(value))
        if args[0] is str and len(set(items)) != len(items):
            raise InputError(f"{key} lists an entry twice")
        return items
    try:
        if not isinstance(value, list) or len(value) != len(args):
            raise InputError(key)
        return tuple(check(v, a, key, bounds) for v, a in zip(value, args, strict=True))
    except InputError:
        kinds = {"float": "finite numbers", "int": "integers"}
        names = {getattr(a, "__name__", "") for a in args}
        plural = kinds.get(names.pop(), "values") if len(names) == 1 else "values"
        wanted = bounds.describe or f"{len(args)} {plural}"
        raise InputError(f"{key} must be {wanted}, got {value!r}") from None
