"""The step kernels' float parameter arrays, laid out from the parameter dataclasses.

A kernel reads its parameters from one flat float64 array (``p[P5.k]``). The slots are not
written by hand: :func:`kernel_layout` derives them from the fields of a robot's parameter
dataclass (``FiveLinkParams``, ``SevenLinkParams`` with its nested ``FSMParams``), in
declaration order, and :func:`pack` fills the array from an instance by the same names. A new
float or bool parameter is therefore a field of the dataclass and its use in the kernel
(``p[P5.new_field]``): no slot constant, no packing line.

Rules, per field: ``float`` / ``bool`` -> one slot of that name; ``float | None`` -> two slots,
``has_<name>`` (1.0 / 0.0) and ``<name>`` (0.0 when None); a nested dataclass -> its own fields,
flattened under their own names (shared names across robots stay shared: ``min_swing_time``);
``int`` fields are counts the kernels keep in their integer buffer, packed there by the fast
controller, and get no float slot. ``extras``: values that are not parameters (gravity, the
control step) appended after the fields, given to :func:`pack` by keyword.

The layout is a named tuple of the slot indices (``P5.k == 0``, ``P5._fields`` the slot names):
numba freezes a global tuple as a constant, so ``p[P5.k]`` compiles to a constant index, and
the Python controllers, which read the same slots through the robots' ``leg_command``
(~20 per 7-link step), pay a C-level attribute read (an ``IntEnum`` member, what this was
before, costs 2-4x that on Python 3.11).
"""

from __future__ import annotations

import collections
import dataclasses
import types
import typing
from collections.abc import Iterator
from typing import Any

import numpy as np

__all__ = ["kernel_layout", "pack"]


def _is_optional_float(hint: Any) -> bool:
    args = typing.get_args(hint)
    return (isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union) and \
        set(args) == {float, type(None)}


def _slots(cls: type) -> Iterator[tuple[str, str]]:
    """(slot name, kind) per float slot of ``cls``'s fields; kind: "value", "has" or "opt"."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            yield from _slots(hint)
        elif hint is float or hint is bool:
            yield f.name, "value"
        elif hint is int:
            continue  # counts: the kernels' integer buffer
        elif _is_optional_float(hint):
            yield f"has_{f.name}", "has"
            yield f.name, "opt"
        else:
            raise TypeError(f"{cls.__name__}.{f.name}: a kernel parameter must be float, bool, "
                            f"int, float | None or a dataclass, got {hint!r}")


def kernel_layout(name: str, params_cls: type, extras: tuple[str, ...] = (),
                  module: str | None = None) -> Any:
    """The slot of each float parameter of ``params_cls`` (then ``extras``), as a named tuple:
    ``layout.<slot name>`` is the slot's index, ``layout._fields`` the names in slot order."""
    names = [slot for slot, _ in _slots(params_cls)] + list(extras)
    seen: set[str] = set()
    for slot in names:
        if slot in seen:
            raise ValueError(f"{params_cls.__name__}: slot {slot!r} appears twice in the "
                             f"kernel layout (a nested field or an extra repeats a name)")
        seen.add(slot)
    cls = collections.namedtuple(name, names, module=module)  # type: ignore[misc]
    cls.params_cls = params_cls  # type: ignore[attr-defined]
    return cls(*range(len(names)))


def _values(params: Any) -> Iterator[tuple[str, float]]:
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if dataclasses.is_dataclass(value):
            yield from _values(value)
        else:
            yield f.name, value


def pack(layout: Any, params: Any, **extras: float) -> np.ndarray:
    """The kernel's float parameter array for ``params`` (an instance of the layout's class)."""
    cls = layout.params_cls
    name_of_layout = type(layout).__name__
    if not isinstance(params, cls):
        raise TypeError(f"expected {cls.__name__}, got {type(params).__name__}")
    kinds = dict(_slots(cls))
    values = dict(_values(params))
    p = np.zeros(len(layout), dtype=np.float64)
    for name, slot in zip(layout._fields, layout, strict=True):
        kind = kinds.get(name)
        if kind is None:
            if name not in extras:
                raise ValueError(f"kernel layout {name_of_layout} needs the extra {name!r}; "
                                 f"given: {sorted(extras)}")
            p[slot] = float(extras[name])
        elif kind == "has":
            p[slot] = float(values[name[len("has_"):]] is not None)
        elif kind == "opt":
            value = values[name]
            p[slot] = 0.0 if value is None else float(value)
        else:
            p[slot] = float(values[name])
    unknown = set(extras) - set(layout._fields)
    if unknown:
        raise ValueError(f"kernel layout {name_of_layout} has no extra(s) {sorted(unknown)}")
    return p
