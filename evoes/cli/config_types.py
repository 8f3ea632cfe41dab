"""A config value's type, read from a setting's annotation (or its default's type where there is
none): described for error messages, and checked, taking YAML's ``1e-2`` (a string) as the number
a float setting asks for."""

import collections.abc
import inspect
import os
import types
import typing


def describe(annotation, default) -> str:
    if annotation is inspect.Parameter.empty:
        return "any value" if default is None or default is inspect.Parameter.empty else describe(type(default), None)
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(dict.fromkeys(describe(a, None) for a in typing.get_args(annotation)))
    names = {
        int: "an integer",
        float: "a number",
        bool: "true or false",
        str: "a string",
        type(None): "null",
        dict: "a mapping",
        list: "a list",
        tuple: "a list",
    }
    if origin is not None:
        annotation = origin
    if annotation in names:
        return names[annotation]
    if annotation is collections.abc.Callable:
        return "a registered name"
    if isinstance(annotation, type) and issubclass(annotation, os.PathLike):
        return "a path"
    return getattr(annotation, "__name__", str(annotation))


def coerce(annotation, default, value):
    """``value`` as the annotation wants it, or raise TypeError. YAML reads ``1e-2`` as a string;
    a number-like string is taken as the number a float argument asks for."""
    if annotation is inspect.Parameter.empty:
        if default is None or default is inspect.Parameter.empty:
            return value
        annotation = float if isinstance(default, float) else list if isinstance(default, tuple) else type(default)
    if annotation is typing.Any:
        return value
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        for member in typing.get_args(annotation):
            try:
                return coerce(member, None, value)
            except TypeError:
                pass
        raise TypeError
    if origin is not None:
        annotation = origin
    if annotation is type(None):
        if value is None:
            return None
    elif annotation is bool:
        if isinstance(value, bool):
            return value
    elif annotation is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif annotation is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return value
        if isinstance(value, str):
            try:
                return float(value)
            except ValueError:
                pass
    elif annotation is str or annotation is collections.abc.Callable:
        if isinstance(value, str):
            return value
    elif isinstance(annotation, type) and issubclass(annotation, os.PathLike):
        if isinstance(value, str):
            return value
    elif annotation in (list, tuple, collections.abc.Sequence):
        if isinstance(value, (list, tuple)):
            return list(value)
    elif annotation in (dict, collections.abc.Mapping):
        if isinstance(value, dict):
            return value
    elif isinstance(annotation, type):
        if isinstance(value, annotation):
            return value
    else:
        return value
    raise TypeError
