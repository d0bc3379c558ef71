"""The planner contract and the registry of global planners (their tunables are ``core.params.Param``)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

from ..params import Param
from ..plan import Plan, Termination
from ..problem import Problem


class Planner(ABC):
    """Base of the global planners: ``__init__`` stores hyperparameters only, ``plan`` searches.

    Subclasses declare ``name`` and ``PARAMS``; keyword arguments not given take the declared default.
    """

    name: ClassVar[str] = "planner"
    PARAMS: ClassVar[dict[str, Param]] = {}
    stochastic: ClassVar[bool] = False

    def __init__(self, **params: Any):
        unknown = set(params) - set(self.PARAMS)
        if unknown:
            raise TypeError(f"{type(self).__name__} got unknown parameter(s) {sorted(unknown)}; it takes {sorted(self.PARAMS)}")
        for key, spec in self.PARAMS.items():
            setattr(self, key, params.get(key, spec.default))
        self._validate_params()

    def _validate_params(self) -> None:
        for key, spec in self.PARAMS.items():
            spec.check(type(self).__name__, key, getattr(self, key))

    def get_params(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.PARAMS}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items() if v != self.PARAMS[k].default)
        return f"{type(self).__name__}({args})"

    @abstractmethod
    def plan(self, problem: Problem, *, termination: Termination | None = None, seed: int | None = None) -> Plan:
        """Search ``problem`` and return a Plan (never raise for an expected failure: it is a status)."""


REGISTRY: dict[str, type[Planner]] = {}


def register(cls: type[Planner]) -> type[Planner]:
    """Class decorator adding a planner to the registry under ``cls.name``."""
    REGISTRY[cls.name] = cls
    return cls


def make_planner(name: str, **params: Any) -> Planner:
    """A planner instance from its registry name (``lattice``, ``aco``, ``aca``, ...)."""
    if name not in REGISTRY:
        raise ValueError(f"unknown planner {name!r}; choose one of {sorted(REGISTRY)}")
    return REGISTRY[name](**params)
