"""Parameter sets as frozen dataclasses: documented fields, validated construction (pure).

A parameter set (an assembly's `<task>.*` parameters, a fixture's variants) is a frozen
dataclass deriving from ParamSet; each field carries its description, and optionally a range
or choices, through param(). ParamSet.create(**values) refuses unknown names, coerces ROS
values (int for float, sequences for tuples, a double array's ints to floats) and validates;
nodes declare the fields as ROS parameters from the same description
(adept_common.ros.params), so node, offline runner and campaign validate alike.
"""

from dataclasses import dataclass, field, fields
import math


class ParamError(ValueError):
    """A parameter value that is unknown, of the wrong type or out of its range."""


def param(default, doc: str, *, low: float = None, high: float = None, choices: tuple = None,
          read_only: bool = False, array: str = None):
    """Return a dataclass field with its description, range or choices.

    array: 'double' or 'string' for a tuple field whose default may be empty.
    """
    return field(default=default, metadata={'doc': doc, 'low': low, 'high': high,
                                            'choices': choices, 'read_only': read_only,
                                            'array': array})


@dataclass(frozen=True)
class ParamSet:
    """Base of every parameter set; subclasses add fields and may override validate()."""

    @classmethod
    def create(cls, **values) -> 'ParamSet':
        """Validate and build; unknown names, wrong types and out-of-range values are errors."""
        params = cls(**cls.coerce(**values))
        for f in fields(cls):
            _check_metadata(f, getattr(params, f.name))
        params.validate()
        return params

    @classmethod
    def coerce(cls, **values) -> dict:
        """Return the values typed as the fields are (not yet validated); unknown names fail."""
        known = {f.name: f for f in fields(cls)}
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise ParamError(f"unknown {cls.label()} parameter(s): {', '.join(unknown)}")
        defaults = cls()
        return {name: _coerce(name, value, getattr(defaults, name),
                              known[name].metadata.get('array'))
                for name, value in values.items()}

    @classmethod
    def label(cls) -> str:
        """How error messages name this set."""
        return cls.__name__

    def validate(self) -> None:
        """Cross-field checks of a subclass (raise ParamError)."""

    def as_dict(self) -> dict:
        """Field values by name (JSON-ready)."""
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v)
                for f in fields(self)}


def _coerce(name: str, value, default, array: str = None):
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ParamError(f'{name} must be true or false, got {value!r}')
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamError(f'{name} must be a number, got {value!r}')
        return float(value)
    if isinstance(default, int):
        if isinstance(value, bool) or not (isinstance(value, int)
                                           or (isinstance(value, float) and value.is_integer())):
            raise ParamError(f'{name} must be an integer, got {value!r}')
        return int(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ParamError(f'{name} must be a string, got {value!r}')
        return value
    if isinstance(default, tuple) or default is None:
        if value is None:
            return ()
        if isinstance(value, (str, bytes)):
            raise ParamError(f'{name} must be a list, got {value!r}')
        try:
            items = tuple(value)
        except TypeError:
            raise ParamError(f'{name} must be a list, got {value!r}') from None
        if (array or 'double') == 'double':      # as the nodes declare it: DOUBLE_ARRAY
            items = tuple(float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                          for v in items)
        return items
    return value


def _check_metadata(f, value) -> None:
    meta = f.metadata
    choices = meta.get('choices')
    if choices is not None and value not in choices:
        raise ParamError(f"{f.name} must be one of {', '.join(map(str, choices))}; got "
                         f"'{value}'")
    low, high = meta.get('low'), meta.get('high')
    if low is None and high is None:
        return
    for v in (value if isinstance(value, tuple) else (value,)):
        if not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise ParamError(f'{f.name} must be finite, got {v!r}')
        if (low is not None and v < low) or (high is not None and v > high):
            raise ParamError(f'{f.name} must lie in [{low:g}, {high:g}], got {v:g}'
                             if low is not None and high is not None else
                             f"{f.name} must be {'>=' if low is not None else '<='} "
                             f'{low if low is not None else high:g}, got {v:g}')


def field_specs(cls) -> list:
    """(name, default, metadata) of every field of a parameter set."""
    defaults = cls()
    return [(f.name, getattr(defaults, f.name), dict(f.metadata)) for f in fields(cls)]
