"""``tactile-glances prior``: the learned prior's split, data, training and export.

* ``prior split`` writes the seeded split of the YCB scans (``assets/prior_split.json``);
* ``prior data --config docs/prior.toml`` makes (or finishes) the training pairs;
* ``prior train --config docs/prior.toml`` trains or resumes (``train`` extra);
* ``prior export --config docs/prior.toml`` writes the ONNX model and its metadata
  (default ``assets/prior/``) from the training folder's checkpoint.
"""

from __future__ import annotations

import argparse
import json
import sys

from core.commands.common import int_at_least, positive_number
from core.errors import ConfigError

HELP = "the learned prior: split the YCB scans, make training data, train, export"
TRAIN_EXTRA = "pip install 'tactile-glances[train]'"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    s = sub.add_parser("split", help="write the seeded split of the YCB scans")
    s.add_argument("--seed", type=int, default=0, help="the split rule's seed (default 0)")
    s.add_argument("--out", metavar="PATH", help="where to write it (default: the shipped file)")
    for name, text in (
        ("data", "make (or finish making) the training pairs; resumable, parallel"),
        ("train", "train (or resume training) the network; checkpoints every few minutes"),
        ("export", "write the ONNX model and its metadata from the training checkpoint"),
    ):
        p = sub.add_parser(name, help=text, description=text)
        p.add_argument("--config", metavar="TOML",
                       help="data, network and training settings (default docs/prior.toml, "
                       "from the current folder)")  # fmt: skip
        if name == "data":
            p.add_argument("--workers", type=int_at_least(1), default=2,
                           help="processes (default 2)")  # fmt: skip
            p.add_argument("--limit", type=int_at_least(1), help="make only the first LIMIT pairs")
        if name == "train":
            p.add_argument("--limit", type=int_at_least(1),
                           help="train on the first LIMIT pairs only")  # fmt: skip
            p.add_argument(
                "--out", metavar="DIR", help="training folder (default: the config's out)"
            )
            p.add_argument("--stop-at", type=int_at_least(0), metavar="STEP",
                           help="end this invocation at STEP (the schedule still runs to steps)")  # fmt: skip
            p.add_argument("--max-minutes", type=positive_number,
                           help="override the config's max_minutes")  # fmt: skip
        if name == "export":
            p.add_argument(
                "--out", metavar="DIR", help="training folder (default: the config's out)"
            )
            p.add_argument(
                "--to", metavar="DIR", help="where the model goes (default assets/prior)"
            )


#: the config ``prior data/train/export`` read without ``--config``, relative to the cwd
DEFAULT_CONFIG = "docs/prior.toml"


def main(args: argparse.Namespace) -> int:
    from core.objects import ycb_names
    from core.prior import config as prior_config
    from core.prior.split import load_split, make_split, split_path

    if args.action == "split":
        from pathlib import Path

        from core.io import atomic_write_json
        from core.prior.split import check_split_target

        if args.seed < 0:
            raise ConfigError(f"--seed: got {args.seed}, expected an integer >= 0")
        split = make_split(ycb_names(), seed=args.seed)
        path = Path(args.out) if args.out else split_path()
        check_split_target(path, split)  # never over a file that is not this split
        atomic_write_json(path, split.to_dict())
        print(f"{path}: {len(split.training_models)} training models, "
              f"{len(split.holdout_models)} holdout models")  # fmt: skip
        return 0
    cfg = prior_config.load_config(args.config or DEFAULT_CONFIG, default=args.config is None)
    split = load_split()
    if args.action == "data":
        from core.prior.data import make_dataset

        folder = make_dataset(cfg.data, split, workers=args.workers, limit=args.limit,
                              progress=print)  # fmt: skip
        print(f"prior data in {folder}")
        return 0
    try:
        from core.prior import train as training  # torch
    except ImportError:
        raise ConfigError(f"prior {args.action} needs torch: {TRAIN_EXTRA}") from None
    from pathlib import Path

    from core.prior.data import data_folder, data_hash, dataset_items, load_dataset

    items = dataset_items(cfg.data, split)
    if getattr(args, "limit", None):
        items = items[: args.limit]
    digest = data_hash(cfg.data, items)
    folder = Path(args.out or cfg.out)
    if args.action == "train":
        tc = cfg.train
        if args.max_minutes is not None:
            from dataclasses import replace

            tc = replace(tc, max_minutes=args.max_minutes)
        state = training.train(
            lambda: load_dataset(data_folder(digest)),  # read only if a step is to run
            folder,
            cfg.net,
            tc,
            meta=prior_config.provenance(cfg, digest, split),
            progress=lambda m: print(m, flush=True),
            stop_at=args.stop_at,
        )
        print(f"{folder}: step {state.step} of {tc.steps} "
              f"({state.seconds / 60:.1f} training minutes){'; done' if state.finished else ''}")  # fmt: skip
        return 0
    from core.prior import export

    to = Path(args.to) if args.to else export.default_model_folder()
    if to.exists() and not to.is_dir():
        raise ConfigError(f"--to {to}: a file, expected a folder for {export.MODEL_NAME}")
    path = export.export_checkpoint(folder, to, cfg.sampling)
    meta = json.loads((path.parent / export.META_NAME).read_text(encoding="utf-8"))
    steps, planned = int(meta["steps"]), int(meta["train"]["steps"])
    print(f"{path}: exported (step {steps} of {planned})")
    if steps < planned:  # said, not refused: a look at a model mid-training is a use
        print(f"tactile-glances prior: warning: {folder}'s training is not finished "
              f"(step {steps} of {planned}); the exported model is the one at step {steps}",
              file=sys.stderr)  # fmt: skip
    return 0
