"""ROS parameters that mirror a config dataclass, validated by the config itself.

Usage in a node (the config may nest dataclasses, giving ``section.field`` names, or be a
mapping ``{prefix: dataclass}``; see :func:`reach_rl_ros.config.ros_parameters.parameter_specs`)::

    self.params = ConfigParameters(self, LearnerConfig(), check=self._check,
                                   on_change=self._apply)
    cfg = self.params.config                  # the validated startup config

- one parameter per leaf field, declared with a ``ParameterDescriptor`` (description, type,
  range where known, read-only for what cannot change at run time);
- startup values from ``--params-file``/``-p``: an invalid one is logged as an error and
  raises :class:`ParameterStartupError` (``main`` then exits with 1);
- at run time, a change builds a candidate config (so ``__post_init__`` validates it) and
  then calls ``check(candidate)``; a ConfigError/ValueError refuses the change with its
  message as the reason. Accepted changes update :attr:`ConfigParameters.config` and call
  ``on_change(config, changed_names)``.

Empty-array defaults cannot be declared by value (rclpy would infer a byte array), and rcl
reads ``[]`` in a params file as "not set": they are declared by type, and "not set" means
the field's default. Writable ones are then set to a typed empty array.

rcl ignores what a params file holds for no declared parameter, silently: a typo in a key
(``lerning.learning_rate``) or in a node's section (``lerner:``) leaves the default in force.
:func:`warn_unknown_parameters` says so, naming the key and the nearest known one; every node
calls it once at startup, after declaring its parameters::

    warn_unknown_parameters(self, self.params.specs)
"""

from __future__ import annotations

import difflib
import re
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, Generic, NoReturn, TypeVar

import yaml
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from reach_rl_ros.config.ros_parameters import (
    ParameterSpec,
    apply_values,
    get_value,
    parameter_specs,
)
from reach_rl_ros.config.validation import ConfigError

C = TypeVar("C")

ROS_TYPES = {
    "bool": Parameter.Type.BOOL,
    "int": Parameter.Type.INTEGER,
    "float": Parameter.Type.DOUBLE,
    "str": Parameter.Type.STRING,
    "bool_array": Parameter.Type.BOOL_ARRAY,
    "int_array": Parameter.Type.INTEGER_ARRAY,
    "float_array": Parameter.Type.DOUBLE_ARRAY,
    "str_array": Parameter.Type.STRING_ARRAY,
}
_TYPE_WORDS = {
    Parameter.Type.BOOL: "a boolean (true/false)",
    Parameter.Type.INTEGER: "an integer",
    Parameter.Type.DOUBLE: "a double (write 1.0, not 1)",
    Parameter.Type.STRING: "a string",
    Parameter.Type.BOOL_ARRAY: "a list of booleans",
    Parameter.Type.INTEGER_ARRAY: "a list of integers",
    Parameter.Type.DOUBLE_ARRAY: "a list of doubles (write 1.0, not 1)",
    Parameter.Type.STRING_ARRAY: "a list of strings",
}


class ParameterStartupError(RuntimeError):
    """The node cannot start with its parameters (the reason has been logged)."""


def descriptor_of(spec: ParameterSpec) -> ParameterDescriptor:
    """The ROS descriptor of one parameter spec (type, description, range, read-only)."""
    kind = ROS_TYPES[spec.kind]
    constraints = spec.constraints
    if spec.range is not None and spec.kind.endswith("_array"):
        # ROS ranges apply to scalars only: an array's item range is told in words (the
        # config checks it).
        each = f"each value in [{spec.range[0]}, {spec.range[1]}]"
        constraints = f"{constraints}; {each}" if constraints else each
    descriptor = ParameterDescriptor(name=spec.name, type=kind.value,
                                     description=spec.description, read_only=spec.read_only,
                                     additional_constraints=constraints)
    if spec.range is not None and kind == Parameter.Type.DOUBLE:
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(spec.range[0]), to_value=float(spec.range[1]), step=0.0)]
    elif spec.range is not None and kind == Parameter.Type.INTEGER:
        descriptor.integer_range = [IntegerRange(
            from_value=int(spec.range[0]), to_value=int(spec.range[1]), step=1)]
    return descriptor


class ConfigParameters(Generic[C]):
    """Declares one ROS parameter per config field and keeps the config in sync with them."""

    def __init__(self, node: Node, defaults: C, *,
                 check: Callable[[C], None] | None = None,
                 on_change: Callable[[C, frozenset[str]], None] | None = None) -> None:
        """``check`` validates a run-time candidate beyond the config's own rules (startup
        checks are the node's own: see :meth:`fail`); ``on_change`` applies an accepted one."""
        self._node = node
        self._check = check
        self._on_change = on_change
        self.specs: tuple[ParameterSpec, ...] = parameter_specs(defaults)
        self._by_name = {spec.name: spec for spec in self.specs}
        values = {}
        for spec in self.specs:
            value = self._declare(spec)
            if value is not None:
                values[spec.name] = value
        try:
            self._config: C = apply_values(defaults, self.specs, values)
        except ConfigError as exc:
            self.fail(f"invalid parameter: {exc}")
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)

    @property
    def config(self) -> C:
        """The current, validated configuration."""
        return self._config

    def fail(self, message: str) -> NoReturn:
        """Log ``message`` as an error and raise :class:`ParameterStartupError`."""
        self._node.get_logger().error(message)
        raise ParameterStartupError(message)

    def _declare(self, spec: ParameterSpec) -> Any:
        """Declare one parameter; its startup value, or None for "not set" (the default)."""
        node = self._node
        kind = ROS_TYPES[spec.kind]
        typed_empty = isinstance(spec.default, list) and not spec.default
        try:
            if typed_empty:
                declared = node.declare_parameter(spec.name, kind, descriptor_of(spec))
            else:
                declared = node.declare_parameter(spec.name, spec.default, descriptor_of(spec))
        except InvalidParameterTypeException as exc:
            self.fail(f"parameter {spec.name} must be {_TYPE_WORDS[kind]}: {exc}")
        except InvalidParameterValueException as exc:
            self.fail(f"invalid parameter {spec.name}: {exc}")
        if declared.type_ == Parameter.Type.NOT_SET:
            if typed_empty and not spec.read_only:
                node.set_parameters([Parameter(spec.name, kind, [])])
            return None
        return declared.value

    def _ours(self, parameters: Iterable[Parameter]) -> dict[str, Any]:
        out = {}
        for p in parameters:
            spec = self._by_name.get(p.name)
            if spec is not None:
                out[p.name] = spec.default if p.type_ == Parameter.Type.NOT_SET else p.value
        return out

    def _candidate(self, values: dict[str, Any]) -> C:
        return apply_values(self._config, self.specs, values)

    def _validate(self, parameters: list[Parameter]) -> SetParametersResult:
        values = self._ours(parameters)
        if not values:
            return SetParametersResult(successful=True)
        try:
            candidate = self._candidate(values)
            if self._check is not None:
                self._check(candidate)
        except (ConfigError, ValueError) as exc:
            self._node.get_logger().warning(f"refused parameter change "
                                            f"{', '.join(values)}: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply(self, parameters: list[Parameter]) -> None:
        values = self._ours(parameters)
        if not values:
            return
        self._config = self._candidate(values)
        shown = ", ".join(f"{name} = {self._shown(value)}" for name, value in values.items())
        self._node.get_logger().info(f"parameters set: {shown}")
        if self._on_change is not None:
            try:
                self._on_change(self._config, frozenset(values))
            except Exception as exc:  # validated already: a bug, but keep the node up
                self._node.get_logger().error(f"applying {', '.join(values)} failed: {exc!r}")

    @staticmethod
    def _shown(value: Any) -> str:
        if isinstance(value, str) and len(value) > 60:
            return repr(value[:57] + "...")
        if not isinstance(value, (str, bool, int, float)):
            return repr(list(value))
        return repr(value)

    def get(self, name: str) -> Any:
        """The current config value behind parameter ``name`` (for messages and tests)."""
        return get_value(self._config, self._by_name[name])


STANDARD_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})
"""Parameters every rclpy node has (besides ``qos_overrides.*``)."""


def params_files(args: Sequence[str]) -> list[str]:
    """The ``--params-file PATH`` arguments among the ROS arguments of a command line
    (between ``--ros-args`` and ``--`` or the end)."""
    files: list[str] = []
    ros = False
    items = iter(args)
    for arg in items:
        if arg == "--ros-args":
            ros = True
        elif arg == "--":
            ros = False
        elif ros and arg == "--params-file":
            path = next(items, None)
            if path is not None:
                files.append(path)
        elif ros and arg.startswith("--params-file="):
            files.append(arg.partition("=")[2])
    return files


def _sections(data: Any, path: tuple[str, ...] = ()) -> Iterator[tuple[str, Any]]:
    """(node path such as ``/ns/learner`` or ``/**``, its ros__parameters) of a params file."""
    if not isinstance(data, dict):
        return
    for key, value in data.items():
        if key == "ros__parameters":
            yield "/" + "/".join(t for p in path for t in str(p).split("/") if t), value
        else:
            yield from _sections(value, (*path, str(key)))


def _section_pattern(section: str) -> re.Pattern[str]:
    """rcl's matching of a section name against a fully qualified node name: ``*`` is one
    name token (or part of one), ``**`` any number of tokens."""
    regex = ""
    for token in section.strip("/").split("/"):
        if token == "**":
            regex += "(?:/[^/]+)*"
        else:
            regex += "/" + re.escape(token).replace(r"\*", "[^/]*")
    return re.compile(regex or "/")


def _names(values: Any, prefix: str = "") -> Iterator[str]:
    """The parameter names of a ros__parameters mapping (nested mappings give a.b names)."""
    if not isinstance(values, dict):
        return
    for key, value in values.items():
        if isinstance(value, dict):
            yield from _names(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}"


def _package_parameter_names() -> frozenset[str]:
    from reach_rl_ros.config.nodes import NODE_CONFIGS

    return frozenset(spec.name for cls in NODE_CONFIGS.values()
                     for spec in parameter_specs(cls()))


OWN_SECTION_SHARE = 0.75
"""A wildcard section is one node's own when at least this share of its keys are that node's
parameters (and no other node of the package has as many): config/<node>.yaml is ``/**``."""


def _own_section(keys: Sequence[str], own: frozenset[str] | set[str]) -> bool:
    """Whether a wildcard section reads as this node's own file (every key of it meant for
    this node) rather than one shared by several nodes (each key meant for some node)."""
    from reach_rl_ros.config.nodes import NODE_CONFIGS

    mine = [k for k in keys if k not in STANDARD_PARAMETERS and not k.startswith("qos_overrides.")]
    if not mine:
        return False
    count = sum(k in own for k in mine)
    if count < OWN_SECTION_SHARE * len(mine):
        return False
    others = ({spec.name for spec in parameter_specs(cls())} for cls in NODE_CONFIGS.values())
    return all(names == own or sum(k in names for k in mine) < count for names in others)


def _nearest(word: str, known: Iterable[str]) -> str | None:
    near = difflib.get_close_matches(word, sorted(known), n=1, cutoff=0.6)
    return near[0] if near else None


def warn_unknown_parameters(node: Any, specs: Iterable[ParameterSpec],
                            args: Sequence[str] | None = None) -> list[str]:
    """Warn about what the node's params files hold that the node will not use.

    The files are the ``--params-file`` arguments of ``args`` (default ``sys.argv``, which is
    what ``rclpy.init`` parses when a node's ``main`` runs). Two kinds of entry are reported:

    * a key in a section that applies to this node (its name, ``/**``, ``/**/name``, ...) that
      is no parameter of it: named with the nearest parameter name (difflib). A wildcard
      section mostly of this node's parameters (config/<node>.yaml is ``/**``) is taken as
      this node's own and checked the same way; in any other wildcard section only keys that
      no node of this package has are reported, since the section is meant for several nodes;
    * a section whose node name matches no node of this package (``lerner:``): named with the
      nearest node name. Only the node nearest to it reports it (every node does when none is
      near), so a launch that gives one file to all nodes says it once.

    ``node`` needs ``get_name``, ``get_fully_qualified_name``, ``get_logger`` and
    ``has_parameter`` (an rclpy Node); a :class:`~reach_rl_ros.nodes.guarded.GuardedNode`'s
    warnings go through its ``faults``. Returns the warnings (for tests).
    """
    from reach_rl_ros.config.nodes import NODE_CONFIGS

    faults = getattr(node, "faults", None)
    warnings: list[str] = []

    def warn(cause: str, text: str) -> None:
        warnings.append(text)
        if faults is not None:
            faults.warn(cause, text)
        else:
            node.get_logger().warning(text)

    own = {spec.name for spec in specs}
    name, fqn = node.get_name(), node.get_fully_qualified_name()
    node_names = set(NODE_CONFIGS) | {name}
    package_names: frozenset[str] | None = None
    for path in params_files(sys.argv if args is None else args):
        try:
            with open(path, encoding="utf-8") as stream:
                data = yaml.safe_load(stream)
        except (OSError, yaml.YAMLError) as exc:
            warn(f"params_file.{path}", f"params file {path}: cannot read it: {exc}")
            continue
        for section, values in _sections(data):
            last = section.rsplit("/", 1)[-1]
            if "*" not in last and last not in node_names:
                near = _nearest(last, node_names)
                if near is None or near == name or near not in NODE_CONFIGS:
                    hint = f"; did you mean {near!r}?" if near else ""
                    warn(f"params_file.section.{section}",
                         f"params file {path}: section {section!r} is for no node of this "
                         f"package (they are {', '.join(sorted(NODE_CONFIGS))}){hint}; "
                         f"its parameters are ignored")
                continue
            if not _section_pattern(section).fullmatch(fqn):
                continue
            keys = list(_names(values))
            shared = "*" in section and not _own_section(keys, own)
            for key in keys:
                if (key in own or key in STANDARD_PARAMETERS or key.startswith("qos_overrides.")
                        or node.has_parameter(key)):
                    continue
                if shared:
                    if package_names is None:
                        package_names = _package_parameter_names()
                    if key in package_names:
                        continue
                near = _nearest(key, own)
                hint = f"did you mean {near!r}?" if near else "no parameter of that name is near"
                warn(f"params_file.{key}",
                     f"params file {path}: {key!r} in section {section!r} is no parameter of "
                     f"{fqn} and is ignored ({hint})")
    return warnings
