"""Parameters of the cores as dataclass fields: the one place a parameter's default, description,
range, choices and live / read-only flag are written (no rclpy here; the nodes declare them with
voxpose_common.ros_node.declare_params).

    @dataclass
    class CleanupParams:
        close_size: int = param(3, "closing kernel, px (0: none)", minimum=0, live=True)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

SCALARS = (bool, int, float, str)


@dataclass(frozen=True)
class ParamInfo:
    """What a node declares about one parameter besides its name and default."""

    description: str = ""
    minimum: float | None = None
    maximum: float | None = None
    live: bool | None = None  # applied while the node runs; None: the declaring group's default
    choices: tuple = ()
    dynamic_typing: bool = False  # any type accepted (`-p source:=0` is an integer on the command line)


def param(default: Any, description: str, *, minimum: float | None = None, maximum: float | None = None,
          live: bool | None = None, choices: tuple = (), dynamic_typing: bool = False) -> Any:
    """A dataclass field that is a ROS parameter (lists get a fresh copy per instance)."""
    info = ParamInfo(description, minimum, maximum, live, tuple(choices), dynamic_typing)
    if isinstance(default, list):
        return dataclasses.field(default_factory=lambda: list(default), metadata={"param": info})
    return dataclasses.field(default=default, metadata={"param": info})


def live_param(default: Any, description: str, *, minimum: float | None = 0.0, maximum: float | None = None,
               choices: tuple = ()) -> Any:
    """A parameter applied while the node runs, not negative unless `minimum` says otherwise (a
    tracker's gates, weights and noise)."""
    return param(default, description, minimum=minimum, maximum=maximum, live=True, choices=choices)


def param_fields(cls: type) -> list[tuple[str, ParamInfo]]:
    """(field name, info) of every field of a parameter dataclass that is a parameter: scalars and
    lists of numbers. TypeError for such a field made without `param` (it would have no
    description for `--help` and `ros2 param describe`)."""
    out = []
    obj = cls()
    for f in dataclasses.fields(cls):
        value = getattr(obj, f.name)
        if not isinstance(value, SCALARS + (list,)):
            continue
        info = f.metadata.get("param")
        if info is None:
            raise TypeError(f"{cls.__name__}.{f.name} is a parameter without a description: make it with param()")
        out.append((f.name, info))
    return out


def check_value(info: ParamInfo, value: Any) -> str | None:
    """Why a value breaks the parameter's range or choices, or None."""
    if info.choices and value not in info.choices:
        return f"must be one of {', '.join(map(str, info.choices))}, not {value!r}"
    if isinstance(value, int | float) and not isinstance(value, bool):
        if not math.isfinite(value):
            return "must be finite"
        if info.minimum is not None and value < info.minimum:
            return f"must be at least {info.minimum:g}"
        if info.maximum is not None and value > info.maximum:
            return f"must be at most {info.maximum:g}"
    return None
