"""Command-line interface: parses options and calls one library function per command.

Known errors (bad input, missing files) become a one-line message and exit code 1.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import sys
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console

from lookaround.core.errors import InputError, LookaroundError
from lookaround.core.plugins import PLUGINS_VARIABLE, load_plugins
from lookaround.data.scan import DEFAULT_MIN_VALID, Pooling
from lookaround.evaluate import DEFAULT_RADIUS
from lookaround.match import Direction, Method, SearchConfig
from lookaround.match.registry import SEARCHES, check_search, search_direction
from lookaround.online import LOCALISER_SETTINGS, IndexKind
from lookaround.represent.config import DEFAULT_DESCRIPTOR_SIZE, DEFAULT_INPUT_SIZE, DEFAULT_WIDTH

app = typer.Typer(
    name="lookaround",
    help="Sequence-based radar place recognition (Look Around You, Gadd et al. 2020).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
SEARCH_DEFAULTS = SearchConfig()
"""The defaults of ``match``'s search options: :class:`SearchConfig`'s own."""

console = Console(stderr=True)
MinValid = Annotated[
    float,
    typer.Option(
        min=0.0, max=1.0, help="refuse scans with fewer valid azimuths than this fraction"
    ),
]


FORCE_HELP = "write into a non-empty folder that this command did not create"


@app.command()
def match(
    map_descriptors: Annotated[Path, typer.Argument(help="map descriptors, (n_map, d) .npy")],
    query_descriptors: Annotated[
        Path, typer.Argument(help="query descriptors, (n_query, d) .npy")
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="matches CSV to write")],
    search: Annotated[
        str,
        typer.Option(
            help="a registered search: nn, seqslam (forward), lay (both directions), their "
            "speed-following (-follow) or odometry-spaced (-spaced) versions, or one a "
            f"plugin registers ({PLUGINS_VARIABLE})"
        ),
    ] = "lay",
    metric: Annotated[
        str | None,
        typer.Option(
            help="descriptor distance: euclidean, cosine, l1 or shift-cosine:SECTORS; "
            "default: the one the map descriptors' embedding recorded, else euclidean"
        ),
    ] = None,
    sequence_length: Annotated[
        int, typer.Option("--sequence-length", "-W", help="W, query scans per sequence")
    ] = SEARCH_DEFAULTS.W,
    enhance_window: Annotated[
        int, typer.Option("--enhance-window", "-R", help="R, contrast enhancement rows")
    ] = SEARCH_DEFAULTS.R,
    vmin: Annotated[
        float, typer.Option(help="slowest map rows per query scan")
    ] = SEARCH_DEFAULTS.vmin,
    vmax: Annotated[
        float, typer.Option(help="fastest map rows per query scan")
    ] = SEARCH_DEFAULTS.vmax,
    rwindow: Annotated[int, typer.Option(help="rows excluded around the best match")] = (
        SEARCH_DEFAULTS.rwindow
    ),
    direction: Annotated[
        Direction | None, typer.Option(help="trajectories searched; default: the search's")
    ] = None,
    method: Annotated[Method, typer.Option(help="exact, or lines (W-independent)")] = (
        SEARCH_DEFAULTS.method
    ),
    causal: Annotated[
        bool, typer.Option(help="window ends at the query (online)")
    ] = SEARCH_DEFAULTS.causal,
    max_step: Annotated[
        int, typer.Option(help="speed-following searches: most map rows per query scan")
    ] = SEARCH_DEFAULTS.max_step,
    step_penalty: Annotated[
        float, typer.Option(help="speed-following searches: cost per change of step")
    ] = SEARCH_DEFAULTS.step_penalty,
    partial: Annotated[
        bool, typer.Option(help="match the scans near the query's ends with part windows")
    ] = SEARCH_DEFAULTS.partial,
    spacing: Annotated[
        float, typer.Option(help="spaced searches: metres of odometry between keyframes")
    ] = SEARCH_DEFAULTS.spacing,
    map_odometry: Annotated[
        Path | None,
        typer.Option(
            help="spaced searches: the map's odometry, a sequence folder (Oxford's "
            "gt/radar_odometry.csv) or odometry positions (.npy or text x y [yaw]), one per row"
        ),
    ] = None,
    query_odometry: Annotated[
        Path | None, typer.Option(help="spaced searches: the query's odometry, the same forms")
    ] = None,
) -> None:
    """Match query descriptors against map descriptors and write one match per query."""
    from lookaround.core.io import load_descriptors
    from lookaround.data.odometry import read_travelled
    from lookaround.data.outputs import check_output_file
    from lookaround.match import Distance, SearchConfig, match_descriptors, save_matches
    from lookaround.represent.embed import descriptor_distance

    check_output_file(out, [map_descriptors, query_descriptors])
    settings = None
    if SEARCHES[check_search(search, "--search")].direction is not None:
        settings = SearchConfig(
            W=sequence_length,
            R=enhance_window,
            vmin=vmin,
            vmax=vmax,
            rwindow=rwindow,
            direction=direction or Direction(search_direction(search)),
            method=method,
            causal=causal,
            max_step=max_step,
            step_penalty=step_penalty,
            partial=partial,
            spacing=spacing,
        )
    distance = Distance.parse(metric or descriptor_distance(map_descriptors))
    map_desc = load_descriptors(map_descriptors)
    query_desc = load_descriptors(query_descriptors)
    odometry = None
    if SEARCHES[search].spaced:
        if map_odometry is None or query_odometry is None:
            raise InputError(
                f"--map-odometry and --query-odometry: search {search!r} spaces its "
                "keyframes by the map's and the query's odometry; give both"
            )
        odometry = (
            read_travelled(map_odometry, len(map_desc), "--map-odometry"),
            read_travelled(query_odometry, len(query_desc), "--query-odometry"),
        )
    matches = match_descriptors(map_desc, query_desc, settings, distance, search, odometry)
    save_matches(matches, out, n_map=len(map_desc))
    console.print(f"{int(matches.defined.sum())} of {len(matches)} queries matched -> {out}")


@app.command()
def evaluate(
    matches_csv: Annotated[Path, typer.Argument(help="matches CSV from 'lookaround match'")],
    map_poses: Annotated[Path, typer.Option(help="map poses: .npy or text, x y [yaw] or KITTI")],
    query_poses: Annotated[Path, typer.Option(help="query poses, same formats")],
    radius: Annotated[float, typer.Option(help="ground-truth radius, metres")] = DEFAULT_RADIUS,
    out: Annotated[Path | None, typer.Option(help="metrics JSON to write")] = None,
    plot: Annotated[Path | None, typer.Option(help="PR curve image to write (.png/.pdf)")] = None,
) -> None:
    """Precision-recall of matches against ground-truth positions."""
    from lookaround.core.io import load_positions, save_json
    from lookaround.data.outputs import check_output_file
    from lookaround.evaluate import evaluate_matches
    from lookaround.match import load_matches
    from lookaround.report import (
        check_figure_path,
        metrics_table,
        new_figure,
        plot_pr_curves,
        save_figure,
    )

    inputs = [matches_csv, map_poses, query_poses]
    for path, option in ((out, "--out"), (plot, "--plot")):
        if path is not None:
            check_output_file(path, [*inputs, plot if path == out else out], option)
    if plot is not None:
        check_figure_path(plot)
    matches = load_matches(matches_csv)
    result = evaluate_matches(
        matches, load_positions(map_poses), load_positions(query_poses), radius
    )
    typer.echo(metrics_table({matches_csv.stem: result.summary}))
    if out is not None:
        save_json({"matches": str(matches_csv), "radius": radius, **result.summary.to_dict()}, out)
    if plot is not None:
        fig, ax = new_figure()
        plot_pr_curves(ax, {matches_csv.stem: result.curve})
        save_figure(fig, plot)


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="output folder")] = Path("runs/demo"),
    seed: Annotated[int, typer.Option(min=0, help="random seed")] = 0,
    quick: Annotated[bool, typer.Option(help="small and fast, for smoke tests")] = False,
    synthetic: Annotated[
        bool, typer.Option(help="only the searches, on synthetic descriptors (seconds)")
    ] = False,
    force: Annotated[bool, typer.Option(help=FORCE_HELP)] = False,
) -> None:
    """The paper's experiment on simulated radar data: simulate, train, embed, evaluate every
    representation under every search of experiments/demo.toml, write the report, print
    Table II."""
    from lookaround.data.outputs import claim_output_folder

    claim_output_folder(out, "demo", force=force)
    if synthetic:
        from lookaround.app.demo import run_demo

        with console.status("starting") as status:
            result = run_demo(
                out, n_scans=400 if quick else 2000, seed=seed, progress=status.update
            )
        typer.echo(result.table)
        console.print(f"report written to {out}/")
        return
    from rich.progress import Progress

    from lookaround.app.demo import run_experiment_demo

    logging.getLogger("distributed").setLevel(logging.WARNING)
    with Progress(console=console) as bar:
        stages: dict[str, Any] = {}

        def tasks_done(stage: str, done: int, total: int) -> None:
            if stage not in stages:
                stages[stage] = bar.add_task(stage, total=total)
            bar.update(stages[stage], completed=done)

        experiment_result = run_experiment_demo(
            out, quick=quick, seed=seed, progress=bar.console.print, task_progress=tasks_done
        )
    typer.echo(experiment_result.table, nl=False)
    console.print(f"report: {experiment_result.report}")


@app.command()
def info(
    path: Annotated[Path, typer.Argument(help="sequence folder or KITTI pose file")],
) -> None:
    """Describe a radar sequence: format, scans, duration, distance, resolution, poses."""
    from lookaround.data import open_sequence
    from lookaround.report.sequences import describe_sequence

    for key, value in describe_sequence(open_sequence(path)).items():
        typer.echo(f"{key:>18}: {value}")


@app.command()
def show(
    path: Annotated[Path, typer.Argument(help="sequence folder")],
    out: Annotated[Path, typer.Option("--out", "-o", help="folder for the PNGs")],
    index: Annotated[int, typer.Option("--index", "-i", help="scan index")] = 0,
    min_valid: MinValid = DEFAULT_MIN_VALID,
    force: Annotated[bool, typer.Option(help=FORCE_HELP)] = False,
) -> None:
    """Write the polar and Cartesian pictures of one scan as PNGs."""
    from lookaround.data import open_sequence
    from lookaround.data.outputs import claim_output_folder
    from lookaround.report.sequences import save_scan_figures

    claim_output_folder(out, "show", [path], force=force)
    for written in save_scan_figures(open_sequence(path, min_valid=min_valid), index, out):
        console.print(f"wrote {written}")


@app.command()
def align(
    map_path: Annotated[Path, typer.Argument(help="map traversal (folder or pose file)")],
    queries: Annotated[list[Path], typer.Argument(help="traversals to align to the map")],
    out: Annotated[Path, typer.Option("--out", "-o", help="output folder")],
    force: Annotated[bool, typer.Option(help=FORCE_HELP)] = False,
) -> None:
    """Align traversals to a map traversal; write aligned poses, residuals and a plot."""
    from lookaround.report.sequences import align_sequences

    result = align_sequences(map_path, queries, out, force=force)
    for a in result.alignments:
        s = a.summary()
        typer.echo(
            f"{s['name']}: residual median {s['residual_median_m']:.2f} m, "
            f"p90 {s['residual_p90_m']:.2f} m, common point {s['common_point']}"
        )
    console.print(f"aligned poses, alignment.json and alignment.png -> {out}/")


@app.command()
def odometry(
    sequence: Annotated[Path, typer.Argument(help="sequence folder")],
    out: Annotated[Path, typer.Option(help="odometry to write: text x y yaw per scan, or .npy")],
    max_range: Annotated[float | None, typer.Option(help="crop scans, metres")] = None,
    min_valid: MinValid = DEFAULT_MIN_VALID,
) -> None:
    """Estimate the vehicle's odometry from its radar scans alone (each scan registered to
    a keyframe scan); the file feeds the spaced searches' --map-odometry, --query-odometry
    and --odometry where the format records no odometry."""
    from rich.progress import Progress

    from lookaround.data import open_sequence
    from lookaround.data.odometry import save_odometry, travelled
    from lookaround.data.outputs import check_output_file
    from lookaround.data.scan_odometry import sequence_scan_odometry

    check_output_file(out, [sequence])
    seq = open_sequence(sequence, max_range=max_range, min_valid=min_valid)
    with Progress(console=console) as bar:
        task = bar.add_task(f"registering {seq.name}", total=len(seq))
        poses = sequence_scan_odometry(seq, progress=lambda done: bar.update(task, completed=done))
    save_odometry(poses, out)
    console.print(
        f"{len(poses)} scans, {travelled(poses)[-1]:.1f} m travelled, heading change "
        f"{np.degrees(np.unwrap(poses[:, 2])[-1]):.1f} deg -> {out}"
    )


@app.command()
def simulate(
    out: Annotated[Path, typer.Argument(help="folder for one Oxford-layout folder per day")],
    days: Annotated[int, typer.Option(help="traversals of the route")] = 8,
    seed: Annotated[int, typer.Option(min=0, help="random seed")] = 0,
    blocks: Annotated[int, typer.Option(help="city blocks along each side")] = 8,
    edges: Annotated[int, typer.Option(help="road segments (block sides) the route drives")] = 30,
    workers: Annotated[int, typer.Option(min=1, help="processes forming scans")] = 2,
    routes: Annotated[
        list[Path] | None,
        typer.Option(
            help="recorded trajectory to drive, one day each (repeatable): a KITTI pose "
            "file, a sequence folder, or a folder of KITTI pose files; replaces --days, "
            "--blocks and --edges"
        ),
    ] = None,
    align: Annotated[
        bool, typer.Option(help="align the --routes to the first before driving them")
    ] = True,
    force: Annotated[bool, typer.Option(help=FORCE_HELP)] = False,
) -> None:
    """Simulate a city, a route with reverse revisits and DAYS traversals of it, or drive
    recorded trajectories (--routes) through one city grown around them."""
    from lookaround.sim import CityConfig, RouteConfig, SimulationConfig, write_simulation
    from lookaround.sim.route import expand_routes

    if routes:
        files = expand_routes(routes)
        config = SimulationConfig(seed=seed, n_days=len(files), routes=files, align_routes=align)
    else:
        config = SimulationConfig(
            seed=seed,
            n_days=days,
            city=CityConfig(blocks_x=blocks, blocks_y=blocks),
            route=RouteConfig(n_edges=edges, retrace_edges=max(1, edges // 10)),
        )
    with console.status("simulating") as status:
        written = write_simulation(
            config, out, workers=workers, progress=status.update, force=force
        )
    for path in written:
        console.print(f"wrote {path}")


def _representation(name: str, model: Path | None, map_sequence: Any):
    """The representation a command asked for: a trained model, or a registered name
    (fitted on ``map_sequence`` when it needs fitting)."""
    from lookaround.represent import NetworkRepresentation, load_model
    from lookaround.represent.registry import (
        REPRESENTATIONS,
        RepresentationSpec,
        build_representation,
    )

    if model is not None:
        return NetworkRepresentation(load_model(model))
    spec = RepresentationSpec(name)
    built = build_representation(spec, range_resolution=map_sequence.range_resolution)
    if REPRESENTATIONS[name].needs_fitting:
        console.print(f"fitting {name} on {map_sequence.name}")
        built = built.fit(map_sequence, seed=spec.seed)
    return built


@app.command()
def embed(
    sequences: Annotated[list[Path], typer.Argument(help="sequence folders")],
    cache: Annotated[Path, typer.Option(help="folder of cached descriptors")],
    representation: Annotated[
        str,
        typer.Option(
            help="a registered representation; vlad and fft-vlad are fitted on the "
            "first sequence (the map)"
        ),
    ] = "kradar",
    model: Annotated[
        Path | None, typer.Option(help="trained network (.safetensors); untrained if absent")
    ] = None,
    downsample: Annotated[int, typer.Option(help="pool this many range bins into one")] = 1,
    max_range: Annotated[float | None, typer.Option(help="crop scans, metres")] = None,
    workers: Annotated[int, typer.Option(min=1, help="processes reading scans")] = 2,
    batch_size: Annotated[int, typer.Option(help="scans embedded together")] = 32,
    min_valid: MinValid = DEFAULT_MIN_VALID,
    force: Annotated[bool, typer.Option(help=FORCE_HELP)] = False,
) -> None:
    """Embed every scan of each sequence; reuse the cache when nothing changed."""
    from rich.progress import Progress, TaskID

    from lookaround.data import open_sequence
    from lookaround.data.outputs import claim_output_folder
    from lookaround.represent.embed import embed_sequence, holds_only_caches

    # a folder of caches that embed_sequence wrote is embed's too
    mine = force or holds_only_caches(cache)
    claim_output_folder(cache, "embed", sequences, force=mine, what="--cache")
    loaded = [
        open_sequence(p, max_range=max_range, downsample=downsample, min_valid=min_valid)
        for p in sequences
    ]
    rep = _representation(representation, model, loaded[0])
    with Progress(console=console) as bar:
        for seq in loaded:
            task = bar.add_task(seq.name, total=len(seq))

            def advance(done: int, total: int, task: TaskID = task) -> None:
                bar.update(task, completed=done)

            result = embed_sequence(
                seq, rep, cache, batch_size=batch_size, workers=workers, progress=advance
            )
            bar.update(task, completed=len(seq))
            state = "reused" if result.reused else "wrote"
            console.print(f"{state} {result.path} {result.descriptors.shape}")


@app.command()
def train(
    context: typer.Context,
    out: Annotated[
        Path,
        typer.Option(
            help="checkpoints and history (resumed if present); with --experiment, the "
            "run folder of 'lookaround run' (checkpoints go to OUT/training/)"
        ),
    ],
    sequences: Annotated[
        list[Path] | None, typer.Argument(help="training sequence folders (not with --experiment)")
    ] = None,
    experiment: Annotated[
        Path | None,
        typer.Option(
            help="train the networks of this experiment file as its training stage would: "
            "the same traversals, train and valid rows and training settings"
        ),
    ] = None,
    poses: Annotated[
        list[Path] | None,
        typer.Option(help="per sequence, poses in one shared frame (KITTI/npy/text)"),
    ] = None,
    alignment: Annotated[
        Path | None,
        typer.Option(
            help="alignment.json of 'lookaround align': the sequences' aligned poses "
            "(scans before the common point are left out)"
        ),
    ] = None,
    validate: Annotated[
        tuple[Path, Path] | None, typer.Option(help="MAP QUERY sequences for recall@1")
    ] = None,
    variant: Annotated[str, typer.Option(help="kradar or vanilla")] = "kradar",
    width: Annotated[float, typer.Option(help="VGG-16 channel multiplier")] = DEFAULT_WIDTH,
    input_size: Annotated[
        tuple[int, int], typer.Option(help="azimuths and range bins fed to the network")
    ] = DEFAULT_INPUT_SIZE,
    descriptor_size: Annotated[
        int, typer.Option(help="NetVLAD output size")
    ] = DEFAULT_DESCRIPTOR_SIZE,
    epochs: Annotated[int, typer.Option(help="epochs in total")] = 10,
    batches_per_epoch: Annotated[
        int | None, typer.Option(help="default: scans / batch size")
    ] = None,
    downsample: Annotated[int, typer.Option(help="pool this many range bins into one")] = 1,
    max_range: Annotated[float | None, typer.Option(help="crop scans, metres")] = None,
    seed: Annotated[int, typer.Option(min=0, help="random seed")] = 0,
    force: Annotated[bool, typer.Option(help=FORCE_HELP)] = False,
) -> None:
    """Train an embedding network with the triplet loss on ground-truth positions, or the
    networks of an experiment file (--experiment; the options of the network and of the
    training then come from its training section)."""
    from lookaround.data.outputs import claim_output_folder

    if experiment is not None:
        if sequences or poses or alignment or validate:
            raise InputError(
                "--experiment takes its traversals and poses from the file: "
                "give no SEQUENCES, --poses, --alignment or --validate"
            )
        for name in (
            "variant",
            "width",
            "input_size",
            "descriptor_size",
            "epochs",
            "batches_per_epoch",
            "downsample",
            "max_range",
            "seed",
        ):
            source = context.get_parameter_source(name)
            if source is not None and source.name != "DEFAULT":  # given by the user
                option = "--" + name.replace("_", "-")
                raise InputError(
                    f"{option}: with --experiment, the experiment file's "
                    "training section sets the network and its training"
                )
        _train_experiment(experiment, out, force)
        return
    if not sequences:
        raise InputError("train needs SEQUENCES or --experiment")
    if poses and alignment is not None:
        raise InputError("--poses and --alignment both give the poses: keep one")
    from lookaround.core.io import load_positions
    from lookaround.data import open_sequence
    from lookaround.data.align import read_aligned_poses
    from lookaround.represent import NetConfig
    from lookaround.represent.training import TrainConfig, train_on_sequences

    claim_output_folder(
        out, "train", [*sequences, *(poses or ()), *(validate or ()), alignment], force=force
    )

    def load(path: Path):
        return open_sequence(path, max_range=max_range, downsample=downsample)

    def positions(paths: list[Path], loaded: list[Any]) -> list[np.ndarray] | None:
        if alignment is not None:
            return [
                read_aligned_poses(alignment, seq.name, len(seq), path)[:, :2]
                for path, seq in zip(paths, loaded, strict=True)
            ]
        return None

    net = NetConfig(
        variant=variant, width=width, input_size=input_size, descriptor_size=descriptor_size
    )
    config = TrainConfig(
        net=net, epochs=epochs, batches_per_epoch=batches_per_epoch, seed=seed, kmeans_scans=64
    )
    loaded = [load(p) for p in sequences]
    validation: tuple[Any, Any] | None = None
    validation_positions: tuple[np.ndarray, np.ndarray] | None = None
    if validate is not None:
        validation = (load(validate[0]), load(validate[1]))
        both = positions(list(validate), list(validation))
        validation_positions = None if both is None else (both[0], both[1])
    result = train_on_sequences(
        loaded,
        out,
        config,
        positions=[load_positions(p) for p in poses] if poses else positions(sequences, loaded),
        validation=validation,
        validation_positions=validation_positions,
    )
    from lookaround.represent.training import BEST, chosen_epoch

    last = result.history[-1]
    console.print(
        f"epoch {int(last['epoch'])}: loss {last['loss']:.4f}, "
        f"recall@1 {last['val_recall_at_1']:.3f} -> {result.checkpoint}"
    )
    if validation is not None:
        chosen = result.history[chosen_epoch(result.history)]
        console.print(
            f"chosen: epoch {int(chosen['epoch'])}, recall@1 {chosen['val_recall_at_1']:.3f} "
            f"(epoch 0: {result.history[0]['val_recall_at_1']:.3f}; a trained epoch must beat "
            f"it by more than the standard error) -> {result.checkpoint.parent / BEST}"
        )


def _train_experiment(experiment: Path, out: Path, force: bool) -> None:
    """``lookaround train --experiment``: the experiment's training stage into ``out``."""
    from lookaround.experiment import load_experiment
    from lookaround.experiment.training import train_experiment

    trained = train_experiment(load_experiment(experiment), out, force=force)
    if int(os.environ.get("RANK", 0)) != 0:  # under torchrun rank 0 alone reports
        return
    if not trained:
        console.print(
            f"{experiment}: no network to train (a [training] section trains the "
            "networks without a checkpoint)",
            markup=False,
        )
    for name, t in trained.items():
        state = "reused" if t.reused else "trained"
        console.print(
            f"{name}: {state} on {t.n_train} train and {t.n_valid} valid scans, "
            f"{t.selected} checkpoint -> {t.checkpoint}"
        )


weights_app = typer.Typer(
    help="The networks that ship trained (kradar-pretrained, vanilla-pretrained).",
    no_args_is_help=True,
)
app.add_typer(weights_app, name="weights")


@weights_app.command("list")
def weights_list() -> None:
    """Print each shipped network's card and check its file against the card's hash."""
    from lookaround.represent.pretrained import load_pretrained, model_cards, weights_folder

    cards = model_cards()
    if not cards:
        console.print(f"no shipped weights in {weights_folder()}", markup=False)
    for name, card in cards.items():
        load_pretrained(name)  # checks the file's and the weights' hashes
        v = card.validation
        print(
            f"{name}: {card.config['variant']} width {card.config['width']}, input "
            f"{card.config['input_size'][0]}x{card.config['input_size'][1]}, "
            f"{card.config['descriptor_size']}-d; epoch {v['epoch']} of {v['epochs']}, "
            f"validation recall@1 {v['recall_at_1']:.3f} (epoch 0: "
            f"{v['start_recall_at_1']:.3f}); sha256 {card.file_sha256[:12]} ok"
        )


@weights_app.command("export")
def weights_export(
    run_folder: Annotated[
        Path,
        typer.Argument(
            help="the --out folder of 'lookaround train --experiment' (or one network's "
            "training folder in it)"
        ),
    ],
    experiment: Annotated[Path, typer.Option(help="the experiment file it was trained by")],
    out: Annotated[Path, typer.Option(help="weights folder to write (cards of others kept)")],
) -> None:
    """Store the networks trained by an experiment as shipped weights: float16
    checkpoints, cards.json and MODEL_CARD.md."""
    from lookaround.experiment.export import export_weights
    from lookaround.experiment.training import RECORD

    run = run_folder.parent.parent if (run_folder / RECORD).is_file() else run_folder
    command = (
        f"lookaround train --experiment {experiment} --out {run} && "
        f"lookaround weights export {run} --experiment {experiment} --out {out}"
    )
    for name, card in export_weights(run_folder, experiment, out, command).items():
        console.print(f"{name}: {out / card.file} ({card.file_sha256[:12]})", markup=False)


map_app = typer.Typer(help="Stored maps for online localisation.", no_args_is_help=True)
app.add_typer(map_app, name="map")


@map_app.command("build")
def map_build(
    sequence: Annotated[Path, typer.Argument(help="the teach run's sequence folder")],
    out: Annotated[Path, typer.Option(help="map folder to write")],
    representation: Annotated[str, typer.Option(help="registered representation")] = "kradar",
    model: Annotated[Path | None, typer.Option(help="trained network (.safetensors)")] = None,
    dtype: Annotated[str, typer.Option(help="float32 or float16 storage")] = "float32",
    pca: Annotated[int | None, typer.Option(help="store PCA-reduced to this size")] = None,
    downsample: Annotated[int, typer.Option(help="pool this many range bins into one")] = 1,
    max_range: Annotated[float | None, typer.Option(help="crop scans, metres")] = None,
    pooling: Annotated[Pooling, typer.Option(help="how --downsample pools")] = Pooling.MEAN,
    candidate_index: Annotated[
        list[IndexKind] | None,
        typer.Option(help="build and store this candidate index with the map (repeatable)"),
    ] = None,
    workers: Annotated[int, typer.Option(min=1, help="processes reading scans")] = 2,
    odometry: Annotated[
        Path | None,
        typer.Option(
            help="the teach run's odometry (.npy or text x y [yaw], one per scan), stored "
            "for 'localise --spacing'; default: its own where its format records it"
        ),
    ] = None,
    min_valid: MinValid = DEFAULT_MIN_VALID,
    force: Annotated[bool, typer.Option(help=FORCE_HELP)] = False,
) -> None:
    """Embed a teach run and store its descriptors, poses and timestamps (and its
    odometry, where known) as a map, with the recipe (scan options and shape,
    representation) that 'lookaround localise' reads."""
    from lookaround.data import open_sequence
    from lookaround.data.odometry import read_travelled
    from lookaround.online import build_map
    from lookaround.represent.registry import RepresentationSpec

    seq = open_sequence(
        sequence, max_range=max_range, downsample=downsample, pooling=pooling, min_valid=min_valid
    )
    spec = RepresentationSpec(representation, None if model is None else str(model))
    travelled = None if odometry is None else read_travelled(odometry, len(seq), "--odometry")
    with console.status(f"embedding {len(seq)} scans of {seq.name}"):
        stored = build_map(
            seq,
            spec,
            out,
            dtype=dtype,
            pca_dim=pca,
            candidate_indices=candidate_index or (),
            workers=workers,
            force=force,
            travelled=travelled,
        )
    indices = "".join(f", {k} index" for k in stored.metadata["candidate_indices"])
    along = "" if stored.travelled is None else f", {stored.travelled[-1]:.0f} m of odometry"
    console.print(
        f"map of {len(seq)} scans ({stored.representation_key}{indices}{along}) -> {out}"
    )


@app.command()
def localise(
    sequence: Annotated[Path, typer.Argument(help="the live run's sequence folder")],
    map_path: Annotated[
        Path, typer.Option("--map", help="map folder from 'lookaround map build'")
    ],
    out: Annotated[Path, typer.Option(help="matches CSV to write")],
    model: Annotated[
        Path | None,
        typer.Option(help="the map's checkpoint, if it moved (must hash to the map's key)"),
    ] = None,
    sequence_length: Annotated[int, typer.Option("--sequence-length", "-W")] = (
        LOCALISER_SETTINGS.W
    ),
    enhance_window: Annotated[int, typer.Option("--enhance-window", "-R")] = (
        LOCALISER_SETTINGS.R
    ),
    rwindow: Annotated[int, typer.Option(help="rows excluded around the best match")] = (
        LOCALISER_SETTINGS.rwindow
    ),
    direction: Annotated[Direction, typer.Option(help="trajectories searched")] = (
        LOCALISER_SETTINGS.direction
    ),
    method: Annotated[
        Method | None,
        typer.Option(
            help="lines (W-independent), exact or follow; default lines, with --spacing exact"
        ),
    ] = None,
    spacing: Annotated[
        float | None,
        typer.Option(
            help="search only at keyframes this many metres of odometry apart (map and "
            "live run), with windows cut at the start, as lay-spaced; default: every scan"
        ),
    ] = None,
    odometry: Annotated[
        Path | None,
        typer.Option(
            help="with --spacing: the live run's odometry (.npy or text x y [yaw], one per "
            "scan); default: its own (Oxford's gt/radar_odometry.csv, a simulated day)"
        ),
    ] = None,
    candidates: Annotated[
        int | None, typer.Option(help="search only near the K nearest map rows of each scan")
    ] = None,
    candidate_votes: Annotated[
        int, typer.Option(help="candidates a searched trajectory must pass (1: all near)")
    ] = 2,
    candidate_index: Annotated[
        IndexKind,
        typer.Option(help="faiss index proposing them: the map's, else built (hnsw: minutes)"),
    ] = IndexKind.IVF,
    precision: Annotated[
        str, typer.Option(help="float64 (equals the batch search) or float32 (faster)")
    ] = "float64",
    min_valid: MinValid = DEFAULT_MIN_VALID,
) -> None:
    """Stream a sequence scan by scan through the online localiser; write its matches.

    The scans are read, and embedded, as the map records it was built. With --spacing the
    search runs over keyframes spaced by odometry (the map's, stored by 'map build'; the
    live run's own or --odometry), and every scan takes its keyframe's match.
    """
    from rich.progress import Progress

    from lookaround.data.odometry import read_travelled, sequence_travelled
    from lookaround.data.outputs import check_output_file
    from lookaround.match import SearchConfig, save_matches
    from lookaround.online import load_map, localise_sequence, map_representation, open_live

    check_output_file(out, [sequence, map_path, model, odometry])
    if odometry is not None and spacing is None:
        raise InputError("--odometry: the live run's odometry spaces keyframes; give --spacing")
    spaced = {} if spacing is None else {"spacing": spacing, "partial": True}
    settings = SearchConfig.build(
        LOCALISER_SETTINGS,
        W=sequence_length,
        R=enhance_window,
        rwindow=rwindow,
        direction=direction,
        method=method or (LOCALISER_SETTINGS.method if spacing is None else Method.EXACT),
        **spaced,
    )
    stored = load_map(map_path)
    seq = open_live(sequence, stored, min_valid=min_valid)
    travelled = None
    if spacing is not None:
        travelled = (
            sequence_travelled(seq, "--spacing")
            if odometry is None
            else read_travelled(odometry, len(seq), "--odometry")
        )
    rep = map_representation(stored, model)
    with Progress(console=console) as bar:
        task = bar.add_task(f"localising {seq.name}", total=len(seq))
        matches, latency = localise_sequence(
            seq,
            rep,
            stored,
            settings,
            candidates=candidates,
            candidate_votes=candidate_votes,
            candidate_index=candidate_index,
            precision=precision,
            travelled=travelled,
            progress=lambda done, total: bar.update(task, completed=done),
        )
    save_matches(matches, out, n_map=len(stored.descriptors))
    latency_ms = latency * 1e3
    console.print(
        f"{int(matches.defined.sum())} of {len(matches)} scans matched -> {out}; search "
        f"latency p50 {np.percentile(latency_ms, 50):.2f} ms, "
        f"p99 {np.percentile(latency_ms, 99):.2f} ms"
    )


@app.command("run")
def run_command(
    experiment: Annotated[Path, typer.Argument(help="experiment file (TOML)")],
    out: Annotated[Path, typer.Option(help="output folder, e.g. runs/NAME")],
    scheduler: Annotated[
        str | None, typer.Option(help="dask scheduler address; default: a local cluster")
    ] = None,
    pdf: Annotated[
        bool, typer.Option("--pdf", help="write each figure as PDF too (as report.pdf = true)")
    ] = False,
    force: Annotated[bool, typer.Option(help=FORCE_HELP)] = False,
) -> None:
    """Run an experiment file: grid search, final pairs, Tables I-II and the report."""
    from lookaround.experiment import ReportConfig, load_experiment, run_experiment
    from lookaround.experiment.tasks import check_scheduler_address

    if scheduler is not None:
        check_scheduler_address(scheduler)
    config = load_experiment(experiment)
    if pdf:
        config = dataclasses.replace(config, report=ReportConfig(pdf=True))
    logging.getLogger("distributed").setLevel(logging.WARNING)  # no per-worker chatter
    command_line = ["lookaround", "run", str(experiment), "--out", str(out)]
    if scheduler is not None:
        command_line += ["--scheduler", scheduler]
    if pdf:
        command_line.append("--pdf")
    if force:
        command_line.append("--force")
    with console.status(f"running {experiment} -> {out}"):
        results = run_experiment(config, out, scheduler, command_line=command_line, force=force)
    typer.echo(results.files["table2"].read_text(), nl=False)
    console.print(
        f"{results.n_tasks} tasks ({results.n_cached} from the cache); report: "
        f"{results.files['report']}"
    )


def run(argv: list[str] | None = None) -> int:
    """Run the CLI on ``argv``; return the exit code instead of exiting. The plugins of
    ``LOOKAROUND_PLUGINS`` are imported first (:func:`lookaround.core.plugins.load_plugins`)."""
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    for handler in logging.getLogger().handlers:  # libraries that set their own logger
        handler.setLevel(logging.WARNING)  # levels (dask's INFO) stay quiet too
    try:
        load_plugins()
        app(args=argv, prog_name="lookaround")  # usage errors: message + SystemExit(2)
    except SystemExit as done:
        return done.code if isinstance(done.code, int) else (0 if done.code is None else 1)
    except (LookaroundError, OSError) as error:
        console.print(f"[red]error:[/red] {error}", highlight=False)
        return 1
    return 0


def main() -> None:
    sys.exit(run())
