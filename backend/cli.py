"""The `mowfleet` command: plan, serve, db."""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "plan":
        from backend.planning.cli import main as plan_main

        return plan_main(argv[1:])

    parser = argparse.ArgumentParser(prog="mowfleet", description="mowfleet fleet and mission system")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("plan", help="plan a coverage path for a field (see `mowfleet plan --help`)")

    serve = sub.add_parser("serve", help="run the backend (API, UI, Zenoh endpoint, simulated mowers)")
    serve.add_argument("--host", default=None)
    serve.add_argument("--port", type=int, default=None)
    serve.add_argument("--sim-mowers", type=int, default=None)
    serve.add_argument("--sim-time-scale", type=float, default=None)

    db = sub.add_parser("db", help="database migrations")
    db_sub = db.add_subparsers(dest="db_command", required=True)
    db_sub.add_parser("upgrade", help="migrate the database to the latest schema")
    db_sub.add_parser("current", help="print the database's schema revision")

    args = parser.parse_args(argv)
    if args.command == "serve":
        from backend.serve import serve as run_server

        return run_server(
            host=args.host, port=args.port, sim_mowers=args.sim_mowers, sim_time_scale=args.sim_time_scale
        )
    if args.command == "db":
        from backend.db.migrate import current, upgrade

        if args.db_command == "upgrade":
            upgrade()
            print("database is at the latest revision")
        else:
            print(current() or "empty")
        return 0
    parser.error(f"unknown command {args.command}")
    return 2


if __name__ == "__main__":
    sys.exit(main())
