"""``tactile-glances report DIR``: thesis-style tables and plots from results folders."""

from __future__ import annotations

import argparse
import sys

from core.commands.common import out_folder

HELP = "tables (Markdown + CSV) and plots of mean Jaccard per touch from a sweep or results folder"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "dir", metavar="DIR", type=out_folder, help="sweep folder or any folder of run results"
    )
    p.add_argument("--no-plots", dest="plots", action="store_false", help="tables only")
    p.add_argument(
        "--export",
        choices=("actvh",),
        default=None,
        help="also write the results in another layout: actvh = per group the npz of dicts "
        "Act-VH's evaluation reads (jaccard_all, chamfer_all, ...: DIR/actvh/<group>.npz), and "
        "per object the Jaccard and Chamfer arrays (DIR/actvh/<group>/<object>.npz)",
    )
    p.add_argument(
        "--looks",
        metavar="LOOKS",
        type=out_folder,
        default=None,
        help="also run every run the report's 'Runs to look at' names again, as it ran, with "
        "its pictures (shape_touches.png, ...), into LOOKS/<the run folder below DIR> (LOOKS outside DIR)",
    )
    p.add_argument(
        "--from-files",
        action="store_true",
        help="with --looks: draw only each named run's film strip, from its files (no run made "
        "again, nothing simulated), as LOOKS/<the run folder below DIR>.png",
    )


def main(args: argparse.Namespace) -> int:
    from core.errors import ResultsError, WriteError
    from core.experiments.export import export_actvh
    from core.experiments.folders import check_report_files
    from core.experiments.report import write_report

    looks = getattr(args, "looks", None)
    if getattr(args, "from_files", False) and looks is None:
        raise ResultsError("--from-files draws the looks: give --looks LOOKS too")
    check_report_files(args.dir)  # a user's own report.md there is never replaced
    if looks is not None:  # before the report is written: a bad --looks changes nothing
        from core.experiments.redraw import check_looks_folder

        check_looks_folder(args.dir, looks)
    try:
        rows, files = write_report(args.dir, plots=args.plots)
        if args.export == "actvh":
            exported = export_actvh(args.dir)
            print(f"export actvh: {len(exported)} files under {args.dir}/actvh")
    except WriteError:  # already one line naming the file
        raise
    except OSError as exc:  # a read-only folder, a full disk: one line, nothing half-written
        raise ResultsError(
            f"{args.dir}: cannot write the report there ({exc.strerror or exc})"
        ) from None
    print(f"report: {len(rows)} groups from {args.dir}; wrote {', '.join(str(f) for f in files)}")
    mixed = [r for r in rows if len(r.commits) > 1]
    if mixed:  # said where it is seen, not only at the end of report.md
        print(f"tactile-glances report: warning: {len(mixed)} group(s) pool runs of more than one "
              "source commit, so their numbers may mix two versions of the code (report.md, "
              "'How these runs were made')", file=sys.stderr)  # fmt: skip
    if looks is not None and getattr(args, "from_files", False):
        from core.experiments.redraw import draw_looks_from_files

        pictures = draw_looks_from_files(args.dir, looks)
        print(f"looks: {len(pictures)} film strips drawn from the runs' files under {looks}")
    elif looks is not None:
        from core.experiments.redraw import draw_looks

        drawn = draw_looks(args.dir, looks)
        print(f"looks: {len(drawn)} runs drawn again under {looks} (each folder's "
              "shape_touches.png shows the projected shape after every touch)")  # fmt: skip
    return 0
