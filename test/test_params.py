"""The one parameter-spec type (spas_control.params.ParamSpec): the algorithms' parameter tables
are ParamSpecs with their units, validated with messages naming the parameter, and declared with
a typed ROS descriptor (spas_node.runtime.descriptor)."""

import math

import pytest
from rcl_interfaces.msg import ParameterType

from spas_control import estimator, force_position
from spas_control.params import ConfigError, ParamSpec
from spas_node.runtime import descriptor


def test_the_algorithms_tables_are_paramspecs_with_their_units():
    K_J = {s.name: s for s in force_position.PARAMETER_SPEC}["K_J"]
    assert isinstance(K_J, ParamSpec) and (K_J.default, K_J.min, K_J.max) == (10.0, 0.1, 60.0)
    assert K_J.unit == "1/s" and K_J.text.endswith(" [1/s]")
    Q = {s.name: s for s in estimator.parameter_spec()}["Q_m2"]
    assert isinstance(Q, ParamSpec) and Q.unit == "m²"


def test_check_accepts_an_int_for_a_float_and_names_the_parameter_and_its_range():
    spec = ParamSpec("gain", 1.0, "a gain", min=0.0, max=2.0, unit="1/s")
    assert spec.check(2) == 2.0 and isinstance(spec.check(2), float)
    with pytest.raises(ConfigError, match=r"'gain' = 3.0 is above its maximum 2.0 .*\[1/s\]"):
        spec.check(3.0)
    with pytest.raises(ConfigError, match="'gain': must be finite"):
        spec.check(math.nan)
    with pytest.raises(ConfigError, match="'mode' = 'x' is not one of"):
        ParamSpec("mode", "a", "mode", choices=("a", "b")).check("x")


def test_the_ros_descriptor_carries_type_range_choices_and_unit():
    d = descriptor(ParamSpec("gain", 1.0, "a gain", min=0.0, max=2.0, unit="1/s"))
    assert d.type == ParameterType.PARAMETER_DOUBLE and d.description == "a gain [1/s]"
    r = d.floating_point_range[0]
    assert (r.from_value, r.to_value) == (0.0, 2.0)
    n = descriptor(ParamSpec("count", 3, "a count", min=1))
    assert n.type == ParameterType.PARAMETER_INTEGER and n.integer_range[0].from_value == 1
    c = descriptor(ParamSpec("mode", "a", "mode", choices=("a", "b")))
    assert c.additional_constraints == "one of ['a', 'b']"
    assert descriptor(ParamSpec("p", [0.5, 1.0], "a point")).type == \
        ParameterType.PARAMETER_DOUBLE_ARRAY
