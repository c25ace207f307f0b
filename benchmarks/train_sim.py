"""Training kRadar on the radar simulator's scans: validation recall@1 before and after.

Trains a small kRadar (width 0.125, input 96 x 64, d = 1024) on two simulated days of a
3 x 3-block city for 4 short epochs, validating on day 0 (map) against day 2 (query).
Prints the per-epoch history (row 0 is the untrained network) and the time taken.

Run: python benchmarks/train_sim.py
"""

from __future__ import annotations

import tempfile
import time

from lookaround.represent import NetConfig
from lookaround.represent.training import TrainConfig, train_on_sequences
from lookaround.sim import CityConfig, RouteConfig, SimulationConfig, simulate


def main() -> None:
    start = time.perf_counter()
    days = simulate(SimulationConfig(seed=3, n_days=3, city=CityConfig(blocks_x=3, blocks_y=3),
                                     route=RouteConfig(n_edges=5, retrace_edges=1)))  # fmt: skip
    config = TrainConfig(
        net=NetConfig(width=0.125, input_size=(96, 64), descriptor_size=1024),
        epochs=4, batches_per_epoch=15, kmeans_scans=64, lr=3e-4,
    )  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        result = train_on_sequences(days[:2], tmp, config, validation=(days[0], days[2]),
                                    progress=False)  # fmt: skip
    print(f"days of {[len(d) for d in days]} scans; epoch, loss, validation recall@1:")
    for row in result.history:
        print(f"  {int(row['epoch'])}  {row['loss']:.4f}  {row['val_recall_at_1']:.3f}")
    print(f"{time.perf_counter() - start:.0f} s (scans are formed on the fly)")


if __name__ == "__main__":
    main()
