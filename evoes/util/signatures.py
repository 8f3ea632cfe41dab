"""Constructor signatures, read for what a registered object is rebuilt from.

A leaf: it imports nothing of evoes, so policies, strategies and the checkpoint's naming
(``evoes.checkpoint.by_name``) can all use it without a circle.
"""

import inspect

KEYWORD = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)


def keyword_parameters(init, skip=()) -> tuple[list[inspect.Parameter], bool]:
    """The parameters of the function ``init`` that can be given by keyword (``self`` and ``skip``
    aside), and whether it takes ``**kwargs``, which it passes on to its base class."""
    parameters = list(inspect.signature(init).parameters.values())[1:]
    named = [p for p in parameters if p.kind in KEYWORD and p.name not in skip]
    return named, any(p.kind is p.VAR_KEYWORD for p in parameters)


def constructor_arguments(obj, skip=()) -> dict:
    """The values of ``obj``'s constructor arguments, read from its attributes of the same names,
    following ``**kwargs`` up to the base classes' ``__init__``."""
    names = []
    for cls in type(obj).__mro__:
        init = cls.__dict__.get("__init__")
        if init is None or cls is object:
            continue
        parameters, forwards = keyword_parameters(init, skip)
        names += [p.name for p in parameters]
        if not forwards:
            break
    return {name: getattr(obj, name) for name in dict.fromkeys(names) if hasattr(obj, name)}
