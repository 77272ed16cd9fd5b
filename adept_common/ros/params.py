"""Declare a parameter set (adept_common.params) as ROS parameters `<prefix><field>`."""

from rclpy.exceptions import ParameterUninitializedException
from rclpy.parameter import Parameter

from adept_common.params import field_specs
from adept_common.ros.node import describe

ARRAY_TYPES = {'double': Parameter.Type.DOUBLE_ARRAY, 'string': Parameter.Type.STRING_ARRAY}


def declare_param_set(node, prefix: str, cls, *, context: str) -> None:
    """Declare every field of cls on node as `<prefix><name>`, with its description."""
    for name, default, meta in field_specs(cls):
        low, high = meta.get('low'), meta.get('high')
        scalar_range = isinstance(default, (int, float)) and not isinstance(default, bool) \
            and low is not None and high is not None
        text = f"{context}: {meta.get('doc', name)}"
        if meta.get('choices'):
            text += f" ({' | '.join(map(str, meta['choices']))})"
        descriptor = describe(text, read_only=meta.get('read_only', False),
                              low=low if scalar_range else None,
                              high=high if scalar_range else None,
                              integer=isinstance(default, int) and not isinstance(default, float))
        if isinstance(default, tuple) or default is None:
            kind = ARRAY_TYPES[meta.get('array') or 'double']
            value = list(default) if default else kind
        else:
            value = default
        node.declare_parameter(prefix + name, value, descriptor)


def param_set_values(node, prefix: str, cls, overrides: dict = None) -> dict:
    """Return the current values of the fields (pending `<prefix><name>` overrides first)."""
    overrides = overrides or {}
    values = {}
    for name, default, _ in field_specs(cls):
        key = prefix + name
        if key in overrides:
            value = overrides[key]
        else:
            try:
                value = node.get_parameter(key).value
            except ParameterUninitializedException:
                value = None
        if isinstance(default, tuple) or default is None:
            value = tuple(value) if value is not None else ()
        values[name] = value
    return values
