"""Parameter schemas: every parameter of a node, written once.

A :class:`Schema` lists a node's parameters (name, type, default, description, bounds,
read-only), in the manner of generate_parameter_library, and its topics, services and
lifecycle transitions.  The node declares its parameters from it
(:meth:`Schema.declare`), reads them back (:meth:`Schema.values`), and checks every change
with it (:meth:`Schema.check`) before its own checks; ``docs/nodes.md`` is generated from
the schemas (:func:`markdown`).

Defaults that come from a config file (the gains of ``controller_file``, the hardware
values of ``system_file``) are :class:`Derived`: a function of a context the node
supplies, evaluated in declaration order, so a derived default may use any parameter
declared before it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

SCALARS = ("bool", "int", "double", "string")
TYPES = SCALARS + ("bool[]", "int[]", "double[]", "string[]")


@dataclass(frozen=True)
class Derived:
    """A default (or bound) computed when the node starts.

    :param doc: where it comes from, for the documentation (``"system_file: actuator.B"``)
    :param fn: ``fn(ctx) -> value``, ``ctx`` being the node's context object
    """

    doc: str
    fn: Callable[[Any], Any]


@dataclass(frozen=True)
class Param:
    """One parameter.  Bounds apply to every element of an array; ``lo_open`` makes the
    lower bound exclusive; ``per_joint`` arrays have one element per joint (or none, with
    ``allow_empty``)."""

    name: str
    type: str
    default: Any
    description: str
    unit: str = ""
    lo: float | Derived | None = None
    hi: float | Derived | None = None
    lo_open: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = False
    per_joint: bool = False
    allow_empty: bool = False
    finite: bool = True

    def __post_init__(self) -> None:
        if self.type not in TYPES:
            raise ValueError(f"parameter {self.name}: type {self.type!r} is not one of {TYPES}")

    @property
    def element(self) -> str:
        return self.type.removesuffix("[]")

    @property
    def is_array(self) -> bool:
        return self.type.endswith("[]")

    def bounds(self, ctx: Any = None) -> tuple[float | None, float | None]:
        def ev(b: Any) -> float | None:
            return b.fn(ctx) if isinstance(b, Derived) else b
        return ev(self.lo), ev(self.hi)

    def constraint_text(self, ctx: Any = None, *, doc: bool = False) -> str:
        """The bounds in words (``each > 0``, ``one per joint``, ``one of a, b``)."""
        parts = []
        lo, hi = (self._bound_doc(self.lo), self._bound_doc(self.hi)) if doc else self.bounds(ctx)
        each = "each " if self.is_array else ""
        if lo is not None and hi is not None and not self.lo_open:
            parts.append(f"{each}in [{_fmt(lo)}, {_fmt(hi)}]")
        else:
            if lo is not None:
                parts.append(f"{each}{'>' if self.lo_open else '>='} {_fmt(lo)}")
            if hi is not None:
                parts.append(f"{each}<= {_fmt(hi)}")
        if self.choices:
            parts.append("one of " + ", ".join(self.choices))
        if self.per_joint:
            parts.append("one per joint" + (" or none" if self.allow_empty else ""))
        return "; ".join(parts)

    @staticmethod
    def _bound_doc(b: Any) -> Any:
        return b.doc if isinstance(b, Derived) else b

    def check(self, value: Any, n: int | None = None, ctx: Any = None) -> str | None:
        """Why ``value`` is not acceptable for this parameter (``None`` when it is)."""
        if self.is_array:
            if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
                return f"{self.name}: expected an array of {self.element}, got {value!r}"
            items = list(value)
            if self.per_joint and n is not None and not (len(items) == n or (self.allow_empty and not items)):
                want = f"{n} values (one per joint)" + (" or none" if self.allow_empty else "")
                return f"{self.name}: expected {want}, got {len(items)}"
            if not items and not self.allow_empty and not self.per_joint:
                return f"{self.name}: expected at least one value, got none"
            for i, x in enumerate(items):
                why = self._check_scalar(x, ctx)
                if why is not None:
                    return f"{self.name}[{i}]: {why}"
            return None
        why = self._check_scalar(value, ctx)
        return None if why is None else f"{self.name}: {why}"

    def _check_scalar(self, x: Any, ctx: Any) -> str | None:
        t = self.element
        if t == "bool":
            return None if isinstance(x, bool) else f"expected true or false, got {x!r}"
        if t == "string":
            if not isinstance(x, str):
                return f"expected a string, got {x!r}"
            if self.choices and x not in self.choices:
                return f"expected one of {', '.join(self.choices)}, got {x!r}"
            return None
        if isinstance(x, bool) or not isinstance(x, (int, float)) or (t == "int" and not isinstance(x, int)):
            return f"expected {'an integer' if t == 'int' else 'a number'}, got {x!r}"
        if self.finite and not math.isfinite(x):
            return f"expected a finite number, got {x!r}"
        lo, hi = self.bounds(ctx)
        if lo is not None and (x <= lo if self.lo_open else x < lo):
            return f"expected {'>' if self.lo_open else '>='} {_fmt(lo)}, got {_fmt(x)}"
        if hi is not None and x > hi:
            return f"expected <= {_fmt(hi)}, got {_fmt(x)}"
        return None


@dataclass(frozen=True)
class Topic:
    """A topic a node publishes or subscribes (``qos``: a profile name of
    :mod:`svea_msgs_py.qos`, e.g. ``CONTROL_PUB``)."""

    name: str
    type: str
    qos: str
    description: str
    when: str = ""


@dataclass(frozen=True)
class Service:
    name: str
    type: str
    description: str


@dataclass(frozen=True)
class Schema:
    """A node's parameters, topics, services and lifecycle, in one place."""

    node: str
    package: str
    executable: str
    summary: str
    params: tuple[Param, ...]
    publishes: tuple[Topic, ...] = ()
    subscribes: tuple[Topic, ...] = ()
    services: tuple[Service, ...] = ()
    lifecycle: tuple[tuple[str, str], ...] = ()
    hosted_in: str = ""
    _index: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        for p in self.params:
            if p.name in self._index:
                raise ValueError(f"{self.node}: parameter {p.name} is declared twice")
            self._index[p.name] = p

    def __getitem__(self, name: str) -> Param:
        return self._index[name]

    def __contains__(self, name: object) -> bool:
        return name in self._index

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    @property
    def tunable(self) -> frozenset[str]:
        return frozenset(p.name for p in self.params if not p.read_only)

    # -- with rclpy ---------------------------------------------------------------------------
    def declare(self, node: Any, ctx: Any = None, n: Callable[[Any], int] | None = None) -> dict[str, Any]:
        """Declare every parameter on ``node`` in order and return the values in force.

        :class:`Derived` defaults and bounds are evaluated on ``ctx``, whose dict ``ctx.v``
        fills up with the values as the declaration proceeds.  Each value is checked
        (``n(ctx)``: the number of joints); a bad one raises
        :class:`~svea_control.core.params.ConfigError` naming the parameter.
        """
        from rclpy.parameter import Parameter

        from ..core.params import ConfigError

        values: dict[str, Any] = ctx.v if ctx is not None else {}
        for p in self.params:
            default = p.default.fn(ctx) if isinstance(p.default, Derived) else p.default
            if p.is_array and isinstance(default, (list, tuple)) and len(default) == 0:
                default = Parameter.Type[_ARRAY_TYPE_NAMES[p.type]]   # rclpy cannot type an empty list
            value = node.declare_parameter(p.name, default, self.descriptor(p, ctx)).value
            if value is None and p.is_array:
                value = []
            values[p.name] = value
            why = p.check(value, n(ctx) if (n is not None and p.per_joint) else None, ctx)
            if why is not None:
                raise ConfigError(p.name, why.split(": ", 1)[1] if ": " in why else why)
        return values

    def descriptor(self, p: Param, ctx: Any = None) -> Any:
        """The rcl ParameterDescriptor of ``p`` (scalar ranges checked by rcl itself)."""
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

        desc = p.description + (f" [{p.unit}]" if p.unit else "")
        d = ParameterDescriptor(description=desc, read_only=p.read_only,
                                additional_constraints=p.constraint_text(ctx))
        lo, hi = p.bounds(ctx)
        if not p.is_array and (lo is not None or hi is not None) and not p.lo_open:
            if p.type == "int":
                d.integer_range = [IntegerRange(from_value=int(lo if lo is not None else -(2**62)),
                                                to_value=int(hi if hi is not None else 2**62), step=0)]
            elif p.type == "double":
                d.floating_point_range = [FloatingPointRange(
                    from_value=float(lo if lo is not None else -1e300),
                    to_value=float(hi if hi is not None else 1e300), step=0.0)]
        return d

    def values(self, node: Any, override: Sequence[Any] = ()) -> dict[str, Any]:
        """Every parameter's value, with ``override`` (rclpy Parameters) applied on top."""
        from rclpy.exceptions import ParameterUninitializedException

        v = {}
        for name in self.names:
            try:
                val = node.get_parameter(name).value
            except ParameterUninitializedException:   # an array declared by type only (empty)
                val = None
            v[name] = [] if val is None and self._index[name].is_array else val
        v.update({p.name: p.value for p in override if p.name in self._index})
        return v

    def check(self, params: Sequence[Any], n: int | None = None, ctx: Any = None) -> str | None:
        """The reason the first unacceptable parameter change is refused (``None``: all pass)."""
        for p in params:
            spec = self._index.get(p.name)
            if spec is None:
                continue
            why = spec.check(p.value, n, ctx)
            if why is not None:
                return f"rejected: {why}"
        return None


_ARRAY_TYPE_NAMES = {"bool[]": "BOOL_ARRAY", "int[]": "INTEGER_ARRAY", "double[]": "DOUBLE_ARRAY",
                     "string[]": "STRING_ARRAY"}


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:g}"
    return str(x)


# -- documentation --------------------------------------------------------------------------------
def _default_doc(p: Param) -> str:
    if isinstance(p.default, Derived):
        return f"from {p.default.doc}" if ":" in p.default.doc else p.default.doc
    d = p.default
    if isinstance(d, bool):
        return "true" if d else "false"
    if isinstance(d, str):
        return f'"{d}"'
    if isinstance(d, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in d) + "]"
    return _fmt(d)


def _cell(s: str) -> str:
    return s.replace("|", "\\|").replace("\n", " ")


def markdown(schemas: Sequence[Schema], qos_text: Mapping[str, str]) -> str:
    """``docs/nodes.md``: per node, its topics, services, lifecycle and parameters."""
    out = ["# Nodes", "",
           "Generated from the nodes' parameter schemas (`svea_control/nodes/schema.py`) by",
           "`python -m svea_sim.node_docs`; a test fails when this file is stale. Names are",
           "relative to the namespace (`/svea` by default); `~/` is the node's own.", "",
           "QoS profiles (`svea_msgs_py.qos`):", ""]
    out += [f"* `{k}`: {v}" for k, v in qos_text.items()]
    out.append("")
    for s in schemas:
        out += [f"## `{s.node}`", "", f"`ros2 run {s.package} {s.executable}`"
                + (f"; also hosted in {s.hosted_in}" if s.hosted_in else "") + ". " + s.summary, ""]
        if s.publishes or s.subscribes:
            out += ["| topic | direction | type | QoS | content |", "|---|---|---|---|---|"]
            for direction, tops in (("pub", s.publishes), ("sub", s.subscribes)):
                for t in tops:
                    what = t.description + (f" ({t.when})" if t.when else "")
                    out.append(f"| `{t.name}` | {direction} | `{t.type}` | `{t.qos}` | {_cell(what)} |")
            out.append("")
        if s.services:
            out += ["| service | type | what it does |", "|---|---|---|"]
            out += [f"| `{v.name}` | `{v.type}` | {_cell(v.description)} |" for v in s.services]
            out.append("")
        if s.lifecycle:
            out += ["| lifecycle transition | what it does |", "|---|---|"]
            out += [f"| {t} | {_cell(d)} |" for t, d in s.lifecycle]
            out.append("")
        out += ["| parameter | type | default | bounds | read-only | description |",
                "|---|---|---|---|---|---|"]
        for p in s.params:
            desc = p.description + (f" [{p.unit}]" if p.unit else "")
            out.append(f"| `{p.name}` | {p.type} | {_cell(_default_doc(p))} | {_cell(p.constraint_text(doc=True))} "
                       f"| {'yes' if p.read_only else ''} | {_cell(desc)} |")
        out.append("")
    return "\n".join(out)
