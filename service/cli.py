"""The ``vdm`` command line."""

from __future__ import annotations

import argparse
import json
import sys


def _cmd_profiles(args) -> int:
    from schemas.profile import ProfileError, list_profiles, load_profile

    if args.action == "list":
        for name, path in list_profiles():
            prof = load_profile(path)
            print(f"{name:20s} {prof.profile_hash()}  tyre={prof.tire.model:8s} {prof.description}")
        return 0
    if args.target is None:
        print(f"vdm profiles {args.action}: a profile name or file is needed", file=sys.stderr)
        return 2
    try:
        prof = load_profile(args.target)
    except ProfileError as e:
        print(f"invalid profile: {e}", file=sys.stderr)
        return 1
    if args.action == "validate":
        print(f"ok: {prof.name} (hash {prof.profile_hash()})")
        return 0
    data = prof.model_dump(mode="json")
    data["hash"] = prof.profile_hash()
    print(json.dumps(data, indent=2))
    return 0


def _lazy(module: str, name: str):
    """A subcommand's entry point, imported only when that subcommand runs."""

    def run(args) -> int:
        import importlib

        return getattr(importlib.import_module(module), name)(args)

    return run


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="vdm", description="Real-time vehicle dynamics model for driving simulators"
    )
    sub = ap.add_subparsers(dest="command", required=True)

    pp = sub.add_parser("profiles", help="list, show or validate vehicle profiles")
    pp.add_argument("action", choices=["list", "show", "validate"])
    pp.add_argument("target", nargs="?", help="profile name or file (show, validate)")
    pp.set_defaults(func=_cmd_profiles)

    sp = sub.add_parser("simulate", help="run a test manoeuvre offline (open or closed loop)")
    from service.manoeuvres import add_simulate_arguments

    add_simulate_arguments(sp)
    sp.set_defaults(func=_lazy("service.manoeuvres", "main_simulate"))

    rp = sub.add_parser("replay", help="replay a measured run (measured steering and speed) and compare")
    from service.replay import add_replay_arguments

    add_replay_arguments(rp)
    rp.set_defaults(func=_lazy("service.replay", "main_replay"))

    rep = sub.add_parser("report", help="run the validation suite and write an HTML report")
    from service.report import add_report_arguments

    add_report_arguments(rep)
    rep.set_defaults(func=_lazy("service.report", "main_report"))

    np_ = sub.add_parser("node", help="run the model as a real-time zenoh node (one rig)")
    from service.node import add_node_arguments

    add_node_arguments(np_)
    np_.set_defaults(func=_lazy("service.node", "main_node"))

    tp = sub.add_parser("telemetry", help="a rig's outputs to Rerun: live or web viewer, one .rrd per run")
    from service.telemetry.process import add_telemetry_arguments

    add_telemetry_arguments(tp)
    tp.set_defaults(func=_lazy("service.telemetry.process", "main_telemetry"))

    gp = sub.add_parser("gateway", help="REST API, web dashboard and live WebSocket for the rigs (FastAPI)")
    from service.gateway.main import add_gateway_arguments

    add_gateway_arguments(gp)
    gp.set_defaults(func=_lazy("service.gateway.main", "main_gateway"))

    svp = sub.add_parser("serve", help="run everything on this machine (the node on tcp/127.0.0.1:7447)")
    svp.add_argument("--rig", default="rig1")
    svp.add_argument("--profile", default="saab-9-3")
    svp.add_argument("--driver", choices=["external", "lane-change", "circle", "idle"], default="external",
                     help="the node's driver: external inputs or a built-in scripted driver")
    svp.add_argument("--endpoint", default="tcp/127.0.0.1:7447", help="where the node listens")
    svp.add_argument("--rerun", nargs="+", default=["serve"], metavar="MODE",
                     help="telemetry: serve (web viewer on 127.0.0.1:9090), spawn, connect URL, off")
    svp.add_argument("--record", default="runs", metavar="DIR", help="telemetry: .rrd per run here, or off")
    svp.add_argument("--api", default="127.0.0.1:8000", help="where the gateway listens (HOST:PORT, or off)")
    svp.add_argument("--token-file", help="the gateway's API tokens (default: $VDM_API_TOKEN or a new one)")
    svp.add_argument("--duration", type=float, help="stop after this many seconds")
    svp.set_defaults(func=_lazy("service.serve", "main_serve"))

    typ = sub.add_parser("tyre", help="tyre model curves (plot) and .tir property file validation (check)")
    from service.tyre_cli import add_tyre_arguments, main_tyre

    add_tyre_arguments(typ)
    typ.set_defaults(func=main_tyre)

    bp = sub.add_parser("bench", help="measure kernel speed, real-time factor and start-up time")
    bp.add_argument("--json", action="store_true", help="print the figures as JSON")
    bp.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per real-time-factor run")
    bp.add_argument("--repeats", type=int, default=5, help="repeats; medians are reported")
    bp.add_argument("--telemetry-seconds", type=float, default=10.0,
                    help="node lateness with telemetry off, then on: seconds per window (0 skips)")
    from service.bench_live import add_live_arguments

    add_live_arguments(bp)  # --live, --live-seconds, --live-consumers
    bp.set_defaults(func=_lazy("service.bench", "main_bench"))

    from service.tools import add_subcommands

    add_subcommands(sub)  # send, listen, schema, router
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
