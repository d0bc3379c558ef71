"""Writes narrow_peaks.npz, the heightmap of ``examples/narrow_peaks.toml`` (deterministic; rerun to regenerate).

A 2 km x 1.5 km heightmap at 10 m cells: gentle rolling ground (0-60 m) with three narrow peaks (one
30 m wide and 300 m tall on the straight start-goal line) and two narrow pits. A check that samples the
ground every few hundred metres, or meshes it at 64 x 64 cells, misses all of them.
"""

from pathlib import Path

import numpy as np

x = np.arange(0.0, 2000.0 + 1e-9, 10.0)
y = np.arange(0.0, 1500.0 + 1e-9, 10.0)
gx, gy = np.meshgrid(x, y)
z = 30.0 + 20.0 * np.sin(gx / 310.0) * np.cos(gy / 270.0) + 10.0 * np.sin((gx + gy) / 150.0)


def spike(cx: float, cy: float, height: float, half_width: float) -> np.ndarray:
    """A cone-like spike: ``height`` (m) at the centre, zero ``half_width`` (m) away."""
    r = np.hypot(gx - cx, gy - cy)
    return height * np.clip(1.0 - r / half_width, 0.0, None)


z += spike(1000.0, 750.0, 300.0, 15.0)  # 30 m wide, 300 m tall, on the start-goal line
z += spike(640.0, 700.0, 260.0, 20.0)
z += spike(1380.0, 820.0, 220.0, 15.0)
z += spike(820.0, 790.0, -120.0, 15.0)  # pits
z += spike(1200.0, 710.0, -150.0, 20.0)
np.savez_compressed(Path(__file__).with_name("narrow_peaks.npz"), x=x, y=y, z=z.round(2))
