"""Bounded effort: a wall-clock deadline and an IPOPT iteration budget, and the callback that enforces them."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass


@dataclass
class Effort:
    """What a refinement may still spend: until ``deadline`` (``time.perf_counter`` s) and ``iterations``
    IPOPT iterations over all its solves. The iteration budget is deterministic (the same call stops at
    the same iterate on any machine); the deadline is not, and is the user's guard against a slow host."""

    deadline: float = math.inf
    iterations: float = math.inf

    def spend(self, iterations: int) -> None:
        self.iterations -= iterations

    def exhausted(self) -> str | None:
        """Why no further solve may start (``"time limit"`` or ``"iteration limit"``), else None."""
        if self.iterations <= 0:
            return "iteration limit"
        if time.perf_counter() > self.deadline:
            return "time limit"
        return None


def deadline_callback(ca, nx: int, ng: int, np_: int):
    """An IPOPT iteration callback that stops the solve once ``callback.deadline`` (perf_counter s) passes;
    ``callback.stopped`` is then ``"time limit"`` (else None). Iteration budgets are IPOPT's ``max_iter``.
    The model calls it every :data:`~.model.CALLBACK_STEP` iterations, so a deadline is seen that late."""

    class Deadline(ca.Callback):
        def __init__(self):
            ca.Callback.__init__(self)
            self.reset(math.inf)
            self.construct("skyroute_deadline", {})

        def reset(self, deadline: float) -> None:
            self.deadline, self.stopped = deadline, None

        def get_n_in(self):
            return ca.nlpsol_n_out()

        def get_n_out(self):
            return 1

        def get_name_in(self, i):
            return ca.nlpsol_out(i)

        def get_name_out(self, i):
            return "ret"

        def get_sparsity_in(self, i):
            name = ca.nlpsol_out(i)
            if name == "f":
                return ca.Sparsity.scalar()
            if name in ("x", "lam_x"):
                return ca.Sparsity.dense(nx)
            if name in ("g", "lam_g"):
                return ca.Sparsity.dense(ng)
            if name == "lam_p":
                return ca.Sparsity.dense(np_)
            return ca.Sparsity(0, 0)

        def eval(self, arg):
            if time.perf_counter() > self.deadline:
                self.stopped = "time limit"
            return [1 if self.stopped else 0]

    return Deadline()
