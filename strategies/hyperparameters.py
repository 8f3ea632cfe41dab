"""Hyperparameters declared once, as class attributes holding their default, type and check.

In the spirit of ``torch.distributions``' ``arg_constraints``: ``sigma = Hyperparameter(0.02, float,
validation.finite_positive)`` in a strategy's class body is all there is to a hyperparameter. The
constructor checks and keeps it under its name, ``inspect.signature`` and ``help()`` show it,
``hyperparameters()`` reports it, a checkpoint saves it and a YAML config accepts it, each read
from the declaration. A subclass adds rows by declaring more. One with an
``__init__(self, *, foo=1, **kwargs)`` of its own gets its rows read once from that signature
when the class is created; its ``__init__`` checks and keeps them.
"""

import inspect
from collections.abc import Callable
from typing import Any

from evoes.util.signatures import keyword_parameters

EMPTY = inspect.Parameter.empty


class Hyperparameter:
    """A hyperparameter: its ``default``, its ``annotation`` (the type a config gives it) and its
    ``check``, an ``evoes.util.validation`` function of (name, value) that returns the value normalised
    or raises (``TypeError`` for a wrong type, ``ValueError`` for a wrong value).

    Args:
        default: the value a strategy gets where none is given (none: the keyword is required).
        annotation: the type shown in the signature and given to a YAML config's value.
        check: ``check(name, value)``, the validation function; None accepts any value.
        name: the attribute's name, set from the class body where not given.
        doc: one line for ``help()``, the class docstring's Hyperparameters section and the docs.
    """

    #: Whether the keywords that no row of the strategy declares are this row's (GMM's ``base``).
    takes_rest = False

    def __init__(
        self,
        default: Any = EMPTY,
        annotation: Any = EMPTY,
        check: Callable[[str, Any], Any] | None = None,
        *,
        name: str | None = None,
        doc: str = "",
    ):
        self.default, self.annotation, self.check, self.name = default, annotation, check, name
        self.__doc__ = doc

    def __set_name__(self, owner, name: str) -> None:
        if self.name not in (None, name):
            raise TypeError(f"the hyperparameter {self.name!r} cannot also be declared as {name!r}")
        self.name = name

    def __get__(self, strategy, owner=None):
        """The declaration, read from the class; the default, read from a strategy that holds no
        value of its own (one unpickled from a file written when its class did not declare the row)."""
        return self if strategy is None else self.default

    def __repr__(self) -> str:
        kind = getattr(self.annotation, "__name__", self.annotation)
        check = getattr(self.check, "func", self.check)
        return f"Hyperparameter({self.default!r}, {kind}, {getattr(check, '__name__', check)})"

    def validate(self, value):
        return value if self.check is None else self.check(self.name, value)

    def plain(self, value) -> dict:
        """``{name: value}`` as ``hyperparameters()`` reports it: a callable by its name."""
        return {self.name: getattr(value, "__name__", repr(value)) if callable(value) else value}

    def schema(self, given: dict) -> dict:
        """The keywords this row stands for in a config whose strategy section is ``given``."""
        return {self.name: self}

    def parameter(self) -> inspect.Parameter:
        return inspect.Parameter(
            self.name, inspect.Parameter.KEYWORD_ONLY, default=self.default, annotation=self.annotation
        )


def declare(cls, inherited_rows: dict, inherited_assigned: dict) -> tuple[dict, dict]:
    """Once, when ``cls`` is created: returns (rows, assigned), the hyperparameters its constructor
    takes (what ``hyperparameters()``, the checkpoint and the config read) and those that
    ``Strategy.__init__`` checks and keeps; sets ``cls.__doc__`` and ``cls.__signature__``.

    A class that declares a row taking the rest (GMM's ``base``) takes its other hyperparameters
    from that row's strategy, not from its parent's rows."""
    own = {name: row for name, row in vars(cls).items() if isinstance(row, Hyperparameter)}
    wraps = any(row.takes_rest for row in own.values())
    assigned = own if wraps else {**inherited_assigned, **own}
    if "__init__" in vars(cls):  # an __init__ of its own takes these, and passes the rest on or not
        parameters, forwards = keyword_parameters(vars(cls)["__init__"])
        signed = {p.name: Hyperparameter(p.default, p.annotation, name=p.name) for p in parameters}
        rows = {**(inherited_rows if forwards else {}), **own, **signed}
    else:
        rows = own if wraps else {**inherited_rows, **own}
    cls.__doc__ = described(cls.__doc__, rows)
    parameters = [row.parameter() for row in rows.values()]
    if any(row.takes_rest for row in rows.values()):
        parameters.append(inspect.Parameter("hyperparameters", inspect.Parameter.VAR_KEYWORD))
    cls.__signature__ = inspect.Signature(parameters)
    return rows, assigned


def described(doc: str | None, rows: dict) -> str:
    """``doc`` with a ``Hyperparameters:`` section listing each row, its default and its sentence,
    as ``help()`` shows it (the section of a parent class's docstring is replaced)."""
    doc = (doc or "").split("\n\n    Hyperparameters:\n", 1)[0].rstrip()
    lines = []
    for row in rows.values():
        kind = (
            ""
            if row.annotation is EMPTY
            else row.annotation.__name__
            if isinstance(row.annotation, type)
            else (str(row.annotation).replace("collections.abc.", "").replace("typing.", ""))
        )
        default = "" if row.default is EMPTY else f", default {row.default!r}"
        sentence = f": {row.__doc__}" if getattr(row, "__doc__", "") and row.__doc__ != type(row).__doc__ else ""
        lines.append(f"        {row.name} ({kind}{default}){sentence}")
    return doc + "\n\n    Hyperparameters:\n" + "\n".join(lines) + "\n"
