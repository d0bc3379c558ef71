"""Adapters that run peer planners (OMPL, python-motion-planning) and skyroute on the same worlds.

Every path, whichever system produced it, goes through :mod:`benchmarks.peers.scoring`: skyroute's
``CostModel`` under two weightings and one verifier, so that the numbers in the peers suite compare.
The peer packages are optional (extra ``[bench]``); each runner reports why it is unavailable instead
of raising, so the harness always completes.
"""
