"""``ikbench plot DIR``: the command line of :mod:`harness.reports.plots`."""

from __future__ import annotations

from pathlib import Path

from ..reports import plots
from ..reports.fmt import safe


def add_subcommand(sub) -> None:
    """Register ``ikbench plot DIR``."""
    p = sub.add_parser("plot", help="PNG figures (and an animation of the arm) next to a run's CSVs",
                       description="Write convergence.png, speed_success.png, singularity.png and "
                                   "arm_<robot>.gif into DIR, beside the CSVs of `ikbench run`.")
    p.add_argument("dir", metavar="DIR", help="a directory written by `ikbench run`")
    p.add_argument("--no-animation", dest="animate", action="store_false",
                   help="skip the rendered GIFs of the arm (they need an OpenGL context: MUJOCO_GL=egl)")
    p.set_defaults(func=cmd_plot)


def cmd_plot(args) -> int:
    """Write the figures, print one line per file and per skipped figure."""
    out = plots.plot_run(args.dir, animate=args.animate)
    d = Path(args.dir)
    for name in out.files:
        print(safe(d / name))
    for name, why in out.skipped.items():
        print(safe(f"skipped {name}: {why}"))
    return 0
