"""IPOPT's time limit: an iteration callback that asks IPOPT to stop once a wall-clock deadline passes."""

from __future__ import annotations

import math
import time


def deadline_callback(ca, nx: int, ng: int, np_: int):
    """An IPOPT iteration callback that stops the solve once ``callback.deadline`` (perf_counter s) passes."""

    class Deadline(ca.Callback):
        def __init__(self):
            ca.Callback.__init__(self)
            self.deadline = math.inf
            self.construct("skyroute_deadline", {})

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
            return [1 if time.perf_counter() > self.deadline else 0]

    return Deadline()
