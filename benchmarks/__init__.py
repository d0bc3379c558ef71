"""skyroute benchmarks: each suite is ``benchmarks/suite_<name>.py`` with ``run(quick=False) -> dict``."""
