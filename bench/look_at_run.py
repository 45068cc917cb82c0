"""One finished run, touch by touch, from its files (no re-run): what its film strip shows, in
numbers. The README's and docs/study.md's numbers about single runs come from here:

    python bench/look_at_run.py results/mug/ideal --cavity --contact 4
    python bench/look_at_run.py results/mug/physical --cavity
    python bench/look_at_run.py looks/runs/<the wood blocks' run>
    python bench/look_at_run.py results/study/runs/NAME --strip NAME.png   # a sweep run's strip

Per touch (0 = before the first): the Jaccard, the projected shape's voxels, its false
(projected only) and missed (truth only) voxels, the effective hypotheses, the outcome and
how many of the touch's observed-empty path voxels lie in the cavity. ``--cavity``: the empty
voxels inside the truth's outline, slice by slice along z (a cup's or a mug's inside), and how
many of them the projected shape fills. ``--contact T``: the hypotheses that have touch T's
contact voxel (value >= 0.5): their weight before and after it and, with ``--cavity``, the
share of the cavity they fill against the others'. ``--strip PNG``: the run's film strip,
drawn from its files (:func:`core.experiments.replay.strip_from_files`: the recorded run,
whatever today's code would do). The beliefs are rebuilt bit for bit
(:mod:`core.experiments.replay`): the Jaccard column is the run's own curve.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy import ndimage

from core.audit import effective_hypotheses
from core.errors import TactileGlancesError
from core.experiments.replay import run_beliefs, run_inputs, strip_from_files
from core.experiments.results import OBSERVATIONS, TOUCHES, parse_vector, read_csv
from core.metrics import jaccard


def cavity_of(truth: np.ndarray) -> np.ndarray:
    """Empty voxels inside the truth's outline, each z slice's holes filled."""
    hull = np.zeros_like(truth)
    for z in range(truth.shape[2]):
        hull[:, :, z] = ndimage.binary_fill_holes(truth[:, :, z])
    return hull & ~truth


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", type=Path, help="a finished run folder (summary.json)")
    ap.add_argument("--cavity", action="store_true", help="count the cavity's filled voxels")
    ap.add_argument("--contact", type=int, default=None, metavar="T",
                    help="the hypotheses that have touch T's contact voxel")  # fmt: skip
    ap.add_argument("--strip", type=Path, default=None, metavar="PNG",
                    help="also draw the run's film strip from its files into PNG")  # fmt: skip
    args = ap.parse_args()
    if args.strip is not None:
        print(f"film strip: {strip_from_files(args.folder, args.strip)}")
    inputs = run_inputs(args.folder)
    g = np.asarray(inputs.ground_truth, dtype=bool)
    rows = read_csv(args.folder / TOUCHES)
    beliefs = list(run_beliefs(args.folder, inputs, rows))  # touches.csv read once
    cav = cavity_of(g) if args.cavity else None
    obs = np.load(args.folder / OBSERVATIONS)  # every touch's path voxels, read once
    if cav is not None:
        print(f"cavity: {int(cav.sum())} voxels (empty, inside the truth's outline per z slice)")
    print("touch | outcome | J | projected | false | missed | effective hypotheses"
          + (" | cavity filled | path voxels in the cavity" if cav is not None else ""))  # fmt: skip
    for t, b in enumerate(beliefs):
        p = b.projected()
        line = (
            f"{t} | {rows[t - 1]['outcome'] if t else '-'} | {jaccard(p, g):.3f} | "
            f"{int(p.sum())} | {int((p & ~g).sum())} | {int((~p & g).sum())} | "
            f"{effective_hypotheses(b.weights):.1f}"
        )
        if cav is not None:
            inside = 0
            if t:
                lo, hi = obs["path_offsets"][t - 1], obs["path_offsets"][t]
                path = obs["path_voxels"][lo:hi]
                inside = int(cav[tuple(path.T)].sum()) if len(path) else 0
            line += f" | {int((p & cav).sum())} | {inside}"
        print(line)
    if args.contact is not None:
        t = int(args.contact)
        contact = parse_vector(rows[t - 1]["contact_voxel"], int)
        if contact is None:
            raise SystemExit(f"touch {t} has no contact voxel")
        before, after = beliefs[t - 1], beliefs[t]
        flat = int(np.ravel_multi_index(tuple(contact), g.shape))
        has = before.flat_hypotheses[:, flat] >= 0.5
        w0 = before.weights / before.weights.sum()
        w1 = after.weights / after.weights.sum()
        print(f"\ntouch {t}: contact {contact.tolist()}, approach {rows[t - 1]['approach']}")
        print(f"  {int(has.sum())} of {has.size} hypotheses have it: weight {w0[has].sum():.3f}"
              f" before, {w1[has].sum():.3f} after")  # fmt: skip
        if cav is not None:
            share = (before.flat_hypotheses[:, cav.reshape(-1)] >= 0.5).mean(axis=1)
            print(f"  cavity filled on average: {share[has].mean():.2f} by those, "
                  f"{share[~has].mean():.2f} by the others")  # fmt: skip


if __name__ == "__main__":
    try:
        main()
    except TactileGlancesError as exc:  # a folder that is not a readable run: one line
        sys.exit(f"look_at_run: error: {exc}")
