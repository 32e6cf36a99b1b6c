"""Parameters declared from a core's dataclass (voxpose_common.params + ros_node.declare_params):
descriptions, ranges and read-only flags come from the field; a bad value from the command line
or a params file is refused with an error and the default used; live fields apply, validated."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from voxpose_common.params import check_value, param, param_fields


@dataclass
class Example:
    gain: float = param(1.5, "a gain", minimum=0.0, maximum=10.0, live=True)
    size: int = param(3, "a size, px", minimum=0)
    mode: str = param("a", "a mode", choices=("a", "b"))
    corner: list = param([0.0, 0.0], "a corner")
    table: dict = field(default_factory=dict)  # not a parameter: not declared


@dataclass
class Undescribed:
    plain: float = 0.25


def test_fields_and_checks_without_ros() -> None:
    fields = dict(param_fields(Example))
    assert list(fields) == ["gain", "size", "mode", "corner"]
    with pytest.raises(TypeError, match="Undescribed.plain is a parameter without a description"):
        param_fields(Undescribed)
    assert fields["gain"].maximum == 10.0 and fields["mode"].choices == ("a", "b")
    assert Example().corner is not Example().corner  # lists are not shared between instances
    assert check_value(fields["gain"], 11.0) == "must be at most 10"
    assert check_value(fields["size"], -1) == "must be at least 0"
    assert check_value(fields["mode"], "c") == "must be one of a, b, not 'c'"
    assert check_value(fields["gain"], float("nan")) == "must be finite"
    assert check_value(fields["gain"], 2.0) is None


@pytest.mark.parametrize(("overrides", "expect"), [
    ([], {"gain": 1.5, "size": 3, "mode": "a"}),
    (["gain:=2.5", "size:=7", "mode:=b"], {"gain": 2.5, "size": 7, "mode": "b"}),
    (["gain:=-1.0", "size:=-4", "mode:=zzz"], {"gain": 1.5, "size": 3, "mode": "a"}),  # refused: defaults
    (["gain:=wide", "size:=2.5"], {"gain": 1.5, "size": 3}),  # the wrong type: defaults, no crash
])
def test_declared_from_the_dataclass(domain_id, overrides, expect) -> None:
    import rclpy
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from voxpose_common.ros_node import LiveParameters, declare_params

    args = ["test", "--ros-args"] + [a for o in overrides for a in ("-p", o)]
    rclpy.init(args=args, domain_id=domain_id)
    try:
        node = Node("params_test")
        live = LiveParameters(node)
        p = declare_params(node, Example, live=live)
        live.activate()
        for key, value in expect.items():
            assert getattr(p, key) == value and node.get_parameter(key).value == value, key
        d = {n: node.describe_parameters([n])[0] for n in ("gain", "size", "mode")}
        assert d["gain"].description == "a gain (applied live)" and not d["gain"].read_only
        assert d["size"].read_only and d["mode"].read_only and not node.has_parameter("table")
        rng = d["gain"].floating_point_range[0]
        assert (rng.from_value, rng.to_value) == (0.0, 10.0)
        assert d["size"].integer_range[0].from_value == 0
        assert node.set_parameters([Parameter("gain", value=4.0)])[0].successful and p.gain == 4.0
        for bad in (Parameter("gain", value=20.0), Parameter("gain", value="x"), Parameter("size", value=5)):
            assert not node.set_parameters([bad])[0].successful, bad.name
        assert p.gain == 4.0 and p.size == expect["size"]
        node.destroy_node()
    finally:
        rclpy.shutdown()
