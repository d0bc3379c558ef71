"""A cache of values derived from objects, kept while each object lives (keyed by identity, not equality).

Each owner holds its own instance (``ground`` its slope tables, ``meshdist`` its FCL mesh objects);
nothing is stored on the objects themselves. Imports nothing of skyroute.
"""

from __future__ import annotations

import weakref


class IdentityCache:
    """Values derived from an object, kept while the object lives (keyed by identity, not equality).

    Scenario objects compare by their fields, and two equal heightmap or mesh entries may name files in
    different folders, so derived data must not be shared by equality.
    """

    def __init__(self):
        self._data: dict[tuple, object] = {}

    def get(self, obj, key, build):
        """The value under ``key`` for ``obj``: ``build()``, called once while ``obj`` lives."""
        k = (id(obj), key)
        if k not in self._data:
            self._data[k] = build()
            ident = id(obj)
            weakref.finalize(obj, self._drop, ident)
        return self._data[k]

    def _drop(self, ident: int) -> None:
        for k in [k for k in self._data if k[0] == ident]:
            del self._data[k]
