"""Training kRadar on the radar simulator's scans: validation recall@1 before and after.

Trains a small kRadar (width 0.125, input 96 x 128, d = 512) on two simulated days of a
3 x 3-block city for 4 short epochs, validating on days 0 and 2 (each the other's map,
recall@1 within 5 m). Prints the per-epoch history (row 0 is the untrained network) and
the time taken; ``benchmarks/bench_training.py`` measures the demo's networks on held-out
test places.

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
        net=NetConfig(width=0.125, input_size=(96, 128), descriptor_size=512),
        epochs=4, batches_per_epoch=15, kmeans_scans=64,
    )  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        result = train_on_sequences(days[:2], tmp, config, validation=(days[0], days[2]),
                                    progress=False)  # fmt: skip
    print(f"days of {[len(d) for d in days]} scans; epoch, loss, validation recall@1, "
          "its gain's standard error:")  # fmt: skip
    for row in result.history:
        print(f"  {int(row['epoch'])}  {row['loss']:.4f}  {row['val_recall_at_1']:.3f}  "
              f"{row['val_gain_se']:.3f}")  # fmt: skip
    print(f"{time.perf_counter() - start:.0f} s (scans are formed on the fly)")


if __name__ == "__main__":
    main()
