"""``gearloss table build|info|clear``: the cached loss tables (gearloss_core.evaluation.tablecache)."""

from __future__ import annotations

from .. import cli
from ..evaluation import tablecache
from ..evaluation.losstable import LossTable


def cmd_table(args) -> int:
    if args.action == "clear":
        removed = tablecache.clear(args.cache_dir)
        print(f"removed {len(removed)} loss table(s) from {tablecache.cache_dir(args.cache_dir)}")
        return 0
    model = cli.build_model(args)
    path = tablecache.table_path(model, directory=args.cache_dir)
    if args.action == "build":
        if path.is_file() and not args.force:
            print(f"up to date: {path}")
            return 0
        tablecache.build_table(model, path, processes=args.processes)
        return 0
    # info
    if not path.is_file():
        print(f"no loss table for this configuration (would be {path}); "
              f"{'built on first use' if tablecache.is_standard(model) else 'the exact solver answers'}")
        return 1
    table = LossTable.load(path)
    print(f"{path} ({path.stat().st_size / 1e6:.1f} MB)")
    print(table.describe())
    return 0


def register(sub, add_common) -> None:
    p = sub.add_parser("table", help="cached loss tables: build, info, clear")
    p.add_argument("action", choices=("build", "info", "clear"),
                   help="build the table of this configuration, describe it, or clear the cache "
                        "directory of its tables")
    p.add_argument("--cache-dir", default=None,
                   help="cache directory (default $GEARLOSS_CACHE_DIR or $XDG_CACHE_HOME/gearloss)")
    p.add_argument("--processes", type=int, default=2, help="worker processes for build")
    p.add_argument("--force", action="store_true", help="build even if the table exists")
    add_common(p)
    p.set_defaults(func=cmd_table)


cli._EXTRA_COMMANDS.append(register)
