"""``intentsim dataset prosthesis``: simulate a world's reaching protocol into a reach
dataset file (the paper's by default; ``--scene surround`` for the surround world)."""

from __future__ import annotations

import argparse
from pathlib import Path

from intentsim.diagrams.commands.output_paths import check_output_file, make_parent
from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.prosthesis.dataset import (
    PROTOCOLS,
    TRACKERS,
    WORLDS,
    describe,
    generate_prosthesis_dataset,
    world_of_scene,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, type=Path, help="output .npz file")
    parser.add_argument("--subjects", type=int, default=None,
                        help="number of subjects (the world's: 10)")
    parser.add_argument("--reaches-per-subject", type=int, default=None,
                        help="reaches per subject (the world's: 16 paper, 18 surround)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (0)")
    parser.add_argument("--protocol", choices=PROTOCOLS, default="clean",
                        help="clean: one clean reach per trial (the paper's); mixed: a quarter "
                             "changes of mind, a quarter movements toward no item (issue 25)")
    parser.add_argument("--scene", default="prosthesis_scene.yaml",
                        help="scene YAML: a path or a shipped scene name (prosthesis, surround)")
    parser.add_argument("--world", choices=sorted(WORLDS), default=None,
                        help="subjects, tracker and protocol size to use (default: the "
                             "scene's own world for a shipped scene, else paper)")
    parser.add_argument("--tracker", choices=sorted(TRACKERS), default=None,
                        help="the tracker that sees the reaches (default: the world's: depth "
                             "for paper, skeleton for surround); --tracker skeleton on the "
                             "paper scene is the paper layout with realistic sensing")


def run(args: argparse.Namespace) -> int:
    check_output_file(args.out, "--out", suffix=".npz")
    scene = ps.resolve_scene(args.scene)
    world = args.world
    if world is None:
        shipped = world_of_scene(args.scene)
        world = shipped.name if shipped is not None else "paper"
    for name in ("subjects", "reaches_per_subject"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {value}")
    dataset = generate_prosthesis_dataset(scene, num_subjects=args.subjects,
                                          reaches_per_subject=args.reaches_per_subject,
                                          seed=args.seed, world=world, progress=True,
                                          protocol=args.protocol,
                                          tracker=TRACKERS[args.tracker]() if args.tracker
                                          else None)
    dataset.save(make_parent(args.out))
    seen = f", {args.tracker} tracker" if args.tracker else ""
    print(f"wrote {args.out} ({world} world{seen})")
    print(describe(dataset))
    return 0
