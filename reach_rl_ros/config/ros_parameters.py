"""Dataclass configs as ROS parameters: the reflection, pure Python (no rclpy).

:func:`parameter_specs` flattens a config (nested dataclasses, or a mapping
``{prefix: dataclass}``) into one :class:`ParameterSpec` per leaf field, named ``field`` or
``section.field``; :func:`apply_values` builds the candidate config for new parameter values,
so the config's ``__post_init__`` validates them. Both are ROS-free so that they, and the params
files in ``config/`` (:mod:`~reach_rl_ros.config.params_file`), can be tested without rclpy;
:mod:`reach_rl_ros.nodes.parameters` turns the specs into declared ROS parameters.

Per-field metadata (see :func:`param`) adds what a ROS parameter descriptor can carry: a
description (default: the field's attribute docstring), a closed range, read-only and a
constraints text. A nested dataclass field may carry :data:`PREFIX` (``""`` flattens its fields
into the parent's names), and :data:`DESCRIPTIONS`, :data:`RANGES`, :data:`READ_ONLY` and
:data:`FIELD_CONSTRAINTS` for fields of a class that cannot carry metadata itself (such as
:class:`~reach_rl_ros.config.components.ArmKinematicsConfig` or
:class:`~reach_rl_ros.config.coaching.CoachRule`), and :data:`ORDER` to list its parameters in
another order than its fields'.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import itertools
import textwrap
import typing
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from reach_rl_ros.config.validation import ConfigError

KINDS = ("bool", "int", "float", "str", "float_array", "str_array", "int_array", "bool_array")
"""Parameter kinds, one per ROS parameter type used (BOOL, INTEGER, DOUBLE, STRING, arrays)."""

DESCRIPTION, RANGE, READ_ONLY, CONSTRAINTS = "description", "range", "read_only", "constraints"
"""Metadata keys of a leaf field (see :func:`param`); ``READ_ONLY`` also on a nested dataclass
field, naming which of its fields are read-only."""
PREFIX, DESCRIPTIONS, RANGES = "parameter_prefix", "descriptions", "ranges"
FIELD_CONSTRAINTS, ORDER = "field_constraints", "parameter_order"
"""Metadata keys of a nested dataclass field: its parameters' prefix (default: the field name;
``""``: none), ``{field: text}`` descriptions, ``{field: (low, high)}`` ranges, ``{field: text}``
constraints, and the order of its parameters (names relative to the prefix; unlisted ones
follow in field order)."""


def param(default: Any, description: str = "", *, range: tuple[float, float] | None = None,
          read_only: bool = False, constraints: str = "") -> Any:
    """A dataclass field with the metadata its ROS parameter descriptor needs.

    ``range`` must match what ``__post_init__`` accepts (it is shown to users, e.g. by
    ``ros2 param describe``, and checked by rclpy before the config sees a value).
    """
    meta: dict[str, Any] = {DESCRIPTION: description, READ_ONLY: read_only,
                            CONSTRAINTS: constraints}
    if range is not None:
        meta[RANGE] = range
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class ParameterSpec:
    """One ROS parameter mirroring one leaf field of a (possibly nested) config."""

    name: str
    """ROS parameter name: ``field`` or ``section.field``."""
    path: tuple[str, ...]
    """Attribute (or mapping key) path from the root config to the field."""
    kind: str
    """One of :data:`KINDS`."""
    default: Any
    """The value in the config the specs were made from, as a ROS value (lists, floats)."""
    description: str = ""
    read_only: bool = False
    range: tuple[float, float] | None = None
    constraints: str = ""

    def to_config(self, value: Any) -> Any:
        """A ROS parameter value as the config field expects it (tuples for arrays)."""
        return _convert(self.name, self.kind, value, tuples=True)

    def to_ros(self, value: Any) -> Any:
        """A config field value as a ROS parameter value of this spec's type (lists)."""
        return _convert(self.name, self.kind, value, tuples=False)


def _convert(name: str, kind: str, value: Any, *, tuples: bool) -> Any:
    scalar = {"bool": bool, "int": int, "float": float, "str": str}
    try:
        if kind in scalar:
            if kind == "bool" and not isinstance(value, bool):
                raise TypeError
            if kind in ("int", "float") and isinstance(value, bool):
                raise TypeError
            if kind == "str" and not isinstance(value, str):
                raise TypeError
            return scalar[kind](value)
        item = scalar[kind.removesuffix("_array")]
        if isinstance(value, str):
            raise TypeError
        items = [item(v) for v in value]
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} must be a {kind.replace('_', ' ')}, got {value!r}") from exc
    return tuple(items) if tuples else items


def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings of a dataclass (the string literal after each field).

    The configs document fields this way; reusing those texts as parameter descriptions keeps
    one source of truth. Empty when the source is not available (e.g. a zipped install).
    """
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError, SyntaxError):
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for stmt, after in itertools.pairwise(body):
            if (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)
                    and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                    and isinstance(after.value.value, str)):
                docs[stmt.target.id] = " ".join(inspect.cleandoc(after.value.value).split())
    return docs


def _kind_of(hint: Any) -> str:
    """The parameter kind of a field from its type hint (a default of ``()`` has no type)."""
    scalars = {bool: "bool", int: "int", float: "float", str: "str"}
    if hint in scalars:
        return scalars[hint]
    if typing.get_origin(hint) is tuple:
        items = {a for a in typing.get_args(hint) if a is not Ellipsis}
        if len(items) == 1 and (item := items.pop()) in scalars:
            return f"{scalars[item]}_array"
    raise TypeError(f"cannot map the type {hint!r} onto a ROS parameter type")


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix and name else prefix or name


def parameter_specs(config: Any) -> tuple[ParameterSpec, ...]:
    """One spec per leaf field of ``config``: a dataclass (nested dataclass fields become
    ``field.sub`` names, or their ``parameter_prefix``) or a mapping ``{prefix: dataclass}``
    (``""`` for top-level names). Raises TypeError on duplicate names or unmappable types."""
    specs = list(_walk(config, "", (), {}))
    seen: dict[str, ParameterSpec] = {}
    for spec in specs:
        if spec.name in seen:
            raise TypeError(f"parameter name {spec.name!r} is used by both "
                            f"{'.'.join(seen[spec.name].path)} and {'.'.join(spec.path)}")
        seen[spec.name] = spec
    return tuple(specs)


def _walk(obj: Any, prefix: str, path: tuple[str, ...],
          extra: Mapping[str, Any]) -> Iterator[ParameterSpec]:
    if isinstance(obj, Mapping):
        for key, sub in obj.items():
            if not dataclasses.is_dataclass(sub):
                raise TypeError(f"config section {key!r} must be a dataclass instance")
            yield from _walk(sub, key, (*path, key), {})
        return
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        raise TypeError(f"expected a dataclass instance or a mapping of them, got {obj!r}")
    specs = list(_fields(obj, prefix, path, extra))
    order = {name: i for i, name in enumerate(extra.get(ORDER, ()))}
    if order:
        relative = len(prefix) + 1 if prefix else 0
        specs.sort(key=lambda s: order.get(s.name[relative:], len(order)))  # stable
    yield from specs


def _fields(obj: Any, prefix: str, path: tuple[str, ...],
            extra: Mapping[str, Any]) -> Iterator[ParameterSpec]:
    hints = typing.get_type_hints(type(obj))
    docs = field_docs(type(obj))
    descriptions = extra.get(DESCRIPTIONS, {})
    ranges = extra.get(RANGES, {})
    constraints = extra.get(FIELD_CONSTRAINTS, {})
    read_only = set(extra.get(READ_ONLY, ()))
    for f in dataclasses.fields(obj):
        if not f.init:
            continue
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            sub_prefix = _join(prefix, f.metadata.get(PREFIX, f.name))
            yield from _walk(value, sub_prefix, (*path, f.name), f.metadata)
            continue
        kind = _kind_of(hints.get(f.name))
        spec = ParameterSpec(
            name=_join(prefix, f.name), path=(*path, f.name), kind=kind, default=None,
            description=(f.metadata.get(DESCRIPTION) or descriptions.get(f.name)
                         or docs.get(f.name, "")),
            read_only=bool(f.metadata.get(READ_ONLY, False) or f.name in read_only),
            range=f.metadata.get(RANGE, ranges.get(f.name)),
            constraints=f.metadata.get(CONSTRAINTS) or constraints.get(f.name, ""))
        yield dataclasses.replace(spec, default=spec.to_ros(value))


def get_value(config: Any, spec: ParameterSpec) -> Any:
    """The current value of ``spec``'s field in ``config``."""
    obj = config
    for key in spec.path:
        obj = obj[key] if isinstance(obj, Mapping) else getattr(obj, key)
    return obj


def apply_values(config: Any, specs: Sequence[ParameterSpec], values: Mapping[str, Any]) -> Any:
    """A copy of ``config`` with ROS parameter ``values`` ({name: value}) applied.

    Every changed dataclass is rebuilt, so its ``__post_init__`` validates the new combination
    and a bad value raises :class:`ConfigError`. Unknown names are errors too.
    """
    by_name = {s.name: s for s in specs}
    updates: dict[str, Any] = {}
    for name, value in values.items():
        if name not in by_name:
            raise ConfigError(f"unknown parameter {name!r}")
        spec = by_name[name]
        node = updates
        for key in spec.path[:-1]:
            node = node.setdefault(key, {})
        node[spec.path[-1]] = spec.to_config(value)
    return _rebuild(config, updates)


def _rebuild(obj: Any, updates: Mapping[str, Any]) -> Any:
    if not updates:
        return obj
    if isinstance(obj, Mapping):
        out = dict(obj)
        for key, sub in updates.items():
            out[key] = _rebuild(obj[key], sub)
        return out
    changes = {}
    for key, value in updates.items():
        current = getattr(obj, key)
        changes[key] = _rebuild(current, value) if dataclasses.is_dataclass(current) else value
    try:
        return dataclasses.replace(obj, **changes)
    except TypeError as exc:  # e.g. a tuple where __post_init__ expected something else
        raise ConfigError(str(exc)) from exc
