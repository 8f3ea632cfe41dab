"""Name → object registries filled from entry points, so plugins register like built-ins."""

from importlib.metadata import entry_points
from typing import Any

from evoes.util import validation


class Registry:
    """Objects registered by name, by code (``register``) or by the entry-point ``group``."""

    def __init__(self, group: str, kind: str):
        self.group = group
        self.kind = kind
        self._items: dict[str, Any] = {}
        self._entry_points = None

    def _discover(self) -> dict:
        if self._entry_points is None:
            self._entry_points = {ep.name: ep for ep in entry_points(group=self.group)}
        return self._entry_points

    def register(self, name: str, obj: Any, *, overwrite: bool = False) -> Any:
        if not isinstance(name, str):
            raise TypeError(f"{self.kind} name must be a non-empty string, got {name!r} ({type(name).__name__})")
        if not name:
            raise ValueError(f"{self.kind} name must be a non-empty string, got {name!r}")
        overwrite = validation.boolean("overwrite", overwrite)
        if not overwrite and name in self._items and self._items[name] is not obj:
            raise ValueError(f"{self.kind} {name!r} is already registered")
        self._items[name] = obj
        return obj

    def get(self, name: str) -> Any:
        if name in self._items:
            return self._items[name]
        entry = self._discover().get(name)
        if entry is None:
            raise validation.unknown(self.kind, name, self.names())
        return self._items.setdefault(name, entry.load())

    def name_of(self, obj: Any, preferred: str | None = None) -> str | None:
        """The name ``obj`` is registered under (by code or by entry point), ``preferred`` first;
        None if it is not registered."""
        if preferred and self._items.get(preferred) is obj:
            return preferred
        for name, item in self._items.items():
            if item is obj:
                return name
        target = f"{getattr(obj, '__module__', '')}:{getattr(obj, '__qualname__', '')}"
        for name, entry in self._discover().items():
            if entry.value == target and self.get(name) is obj:
                return name
        return None

    def names(self) -> list[str]:
        return sorted(set(self._items) | set(self._discover()))

    def __contains__(self, name: str) -> bool:
        return name in self._items or name in self._discover()
