"""``mvlab-rec``: record's subcommands (info, export, recover) plus rerun conversion and viewing.

    mvlab-rec rerun FILE.mcap -o FILE.rrd     # a .rrd with the task's blueprint
    mvlab-rec view FILE                       # native viewer (needs a display)
    mvlab-rec view FILE --web                 # web viewer on localhost; prints the URL
"""

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from mvlab.record.cli import build_parser
from mvlab.record.cli import main as record_main


def _conversion(args: argparse.Namespace) -> dict:
    return {"views": not args.no_views, "views_source": args.views_source,
            "views_experiment": args.views_experiment}


def _rerun(args: argparse.Namespace) -> str:
    from mvlab.inspect.rerun import write_rrd

    out = write_rrd(args.file, args.output, overwrite=args.force, **_conversion(args))
    return f"wrote {out}"


def _view(args: argparse.Namespace) -> str:
    from mvlab.inspect.viewer import view

    status = view(args.file, web=args.web, web_port=args.web_port, grpc_port=args.grpc_port,
                  announce=lambda line: print(line, flush=True), **_conversion(args))
    return f"viewer closed (status {status})"


def _conversion_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--no-views", action="store_true",
                        help="leave out the object views re-rendered at each ask")
    parser.add_argument("--views-source", type=Path,
                        help="recording of the object clouds the run read (default: the one the "
                             "recording names)")
    parser.add_argument("--views-experiment", type=int, default=0,
                        help="experiment whose asks get their views drawn (default 0)")


def add_inspect_commands(commands) -> None:
    """The rerun and view subcommands on ``mvlab-rec``'s subparsers."""
    rerun = commands.add_parser(
        "rerun", help="write a rerun .rrd with the task's blueprint",
        description="Convert a recording into a rerun .rrd file with the panels of its task's "
        "blueprint; open it with: rerun OUT.rrd, or: mvlab-rec view OUT.rrd.")
    rerun.add_argument("file", type=Path)
    rerun.add_argument("-o", "--output", type=Path, required=True, help="OUT.rrd")
    rerun.add_argument("--force", action="store_true", help="replace an existing output")
    _conversion_options(rerun)
    rerun.set_defaults(run=_rerun)

    view = commands.add_parser(
        "view", help="open a recording (.mcap or .rrd) in rerun's viewer",
        description="Open a recording in rerun's native viewer (needs a display), or with --web "
        "serve rerun's web viewer on localhost and print the address to open.")
    view.add_argument("file", type=Path)
    view.add_argument("--web", action="store_true",
                      help="serve rerun's web viewer on localhost and print its URL")
    view.add_argument("--web-port", type=int, default=9090, help="web viewer port (0: free)")
    view.add_argument("--grpc-port", type=int, default=9876, help="gRPC proxy port (0: free)")
    _conversion_options(view)
    view.set_defaults(run=_view)


def main(argv: Sequence[str] | None = None) -> int:
    """``mvlab-rec`` with every subcommand; bad input prints one error line and returns 1."""
    return record_main(argv, build_parser(add_inspect_commands))


if __name__ == "__main__":
    sys.exit(main())
