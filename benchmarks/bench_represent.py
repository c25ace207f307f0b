"""Representation benchmark: scans per second for inference and training, on this machine.

Input: polar scans of 400 azimuths x 3768 range bins (the Oxford Navtech CTS350-X format;
the real scans of ../shared/data/oxford-tiny when present, random ones otherwise),
area-resized inside the network to its input size (default 400 x 128).

1. Inference: ``embed`` of batches of 16 scans (resize included), per representation
   (raw-polar, kradar and vanilla at the default width 0.25 and the paper's full width 1.0).
2. Training: one Adam step of the triplet loss with online mining (forward, backward,
   update) on a batch of P x M scans, per network; scans per second = batch / step time.
3. ``--paper-size``: instead, the paper's size (width 1, the whole 400 x 3768 scan as
   input, d = 4096, ``experiments/pretrain-full.toml``): seconds and memory of one forward
   and backward pass of one scan per network, the memory a training batch needs per scan
   (peak resident memory growth on CPU, peak allocation on CUDA).

Run: python benchmarks/bench_represent.py [--quick | --paper-size] [--threads 2]
     [--device cpu|cuda]
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np
import torch
from pytorch_metric_learning.losses import TripletMarginLoss
from pytorch_metric_learning.miners import TripletMarginMiner

from lookaround.represent import NetConfig, NetworkRepresentation, RawPolar, make_net

N_AZ, N_BINS = 400, 3768
OXFORD_HEADER_COLUMNS = 11


def load_scans(n: int) -> tuple[np.ndarray, str]:
    """``(n, 400, 3768)`` float32 scans: real Oxford ones (repeated) if found, else random."""
    root = Path(
        os.environ.get("LOOKAROUND_SHARED_DATA", Path(__file__).parents[2] / "shared/data")
    )
    files = sorted((root / "oxford-tiny" / "radar").glob("*.png"))
    if files:
        from PIL import Image

        real = [np.asarray(Image.open(f))[:, OXFORD_HEADER_COLUMNS:] for f in files]
        stack = np.stack([real[i % len(real)] for i in range(n)]).astype(np.float32) / 255
        return stack, f"real Oxford scans ({len(files)} files, repeated)"
    rng = np.random.default_rng(0)
    return rng.random((n, N_AZ, N_BINS), dtype=np.float32), "random scans (no real data found)"


def best_of(repeats: int, fn) -> float:
    """Fastest wall time of ``repeats`` calls, after one warm-up call, in seconds."""
    fn()
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def bench_inference(rep, scans: np.ndarray, repeats: int) -> float:
    return len(scans) / best_of(repeats, lambda: rep.embed(scans))


def bench_training(net, scans: np.ndarray, places: int, device: str, repeats: int) -> float:
    net.train().to(device)
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-5)
    miner = TripletMarginMiner(margin=0.1, type_of_triplets="semihard")
    loss_fn = TripletMarginLoss(margin=0.1)
    x = torch.from_numpy(scans).to(device)
    labels = torch.arange(places).repeat_interleave(len(scans) // places).to(device)

    def step() -> None:
        emb = net(x)
        loss = loss_fn(emb, labels, miner(emb, labels))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if device == "cuda":
            torch.cuda.synchronize()

    return len(scans) / best_of(repeats, step)


def bench_paper_size(variant: str, device: str) -> tuple[float, float]:
    """Seconds and GB of one forward and backward pass of one random 400 x 3768 scan through
    the paper's network (no warm-up: one pass takes minutes on a CPU)."""
    net = make_net(
        NetConfig(variant=variant, width=1.0, input_size=(N_AZ, N_BINS), descriptor_size=4096)
    ).to(device)
    x = torch.rand(1, N_AZ, N_BINS, device=device)
    if device == "cuda":
        torch.cuda.reset_peak_memory_stats()
        before = torch.cuda.memory_allocated()
    else:
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    start = time.perf_counter()
    net(x).pow(2).sum().backward()
    if device == "cuda":
        torch.cuda.synchronize()
        grown = torch.cuda.max_memory_allocated() - before
    else:
        grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - before
    return time.perf_counter() - start, grown / 1e9


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="default width only, 1 repeat")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--device", default="cpu", choices=["cpu", "cuda"])
    parser.add_argument("--paper-size", action="store_true", help="width 1 on 400 x 3768 only")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, device {args.device}")
    if args.paper_size:
        print("the paper's size: width 1, input 400 x 3768, d = 4096; one scan forward + backward")
        for variant in ("kradar", "vanilla"):
            seconds, gigabytes = bench_paper_size(variant, args.device)
            print(f"  {variant:<8} {seconds:8.1f} s   {gigabytes:6.2f} GB a scan")
        return 0
    repeats = 1 if args.quick else 3
    widths = (0.25,) if args.quick else (0.25, 1.0)
    scans, source = load_scans(32)
    print(f"input: {source}, {N_AZ} x {N_BINS} (azimuths x range bins) float32")

    print("\ninference (batches of 16, resize included)")
    raw = RawPolar()
    rate = bench_inference(raw, scans[:16], repeats)
    print(f"  {'raw-polar 64x64 thumbnail':<32} {rate:8.1f} scans/s   (d = {raw.dim})")
    for width in widths:
        for variant in ("kradar", "vanilla"):
            config = NetConfig(variant=variant, width=width)
            rep = NetworkRepresentation(make_net(config), batch_size=16, device=args.device)
            rate = bench_inference(rep, scans[:16], repeats)
            label = f"{variant} width {width} in {config.input_size[0]}x{config.input_size[1]}"
            print(f"  {label:<32} {rate:8.1f} scans/s   (d = {rep.dim})")

    print("\ntraining (one Adam step of triplet loss + online mining)")
    for width in widths:
        batch, places = (32, 8) if width < 1 or args.device == "cuda" else (8, 4)
        for variant in ("kradar", "vanilla"):
            net = make_net(NetConfig(variant=variant, width=width))
            rate = bench_training(net, scans[:batch], places, args.device, repeats)
            label = f"{variant} width {width}, batch {places}x{batch // places}"
            print(f"  {label:<32} {rate:8.1f} scans/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
