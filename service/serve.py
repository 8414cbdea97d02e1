"""``vdm serve``: everything on one machine, the embedded default.

Starts the node as a child process listening on tcp/127.0.0.1:7447 and the gateway (REST API and
dashboard, ``--api``, default 127.0.0.1:8000) connected to it, prints what runs where (the dashboard
URL with its token), and stops everything on Ctrl-C or SIGTERM. Children die with
the parent (PR_SET_PDEATHSIG), even if it is killed.
"""

from __future__ import annotations

import ctypes
import signal
import subprocess
import sys
import time

PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


def spawn(argv: list[str], env: dict | None = None) -> subprocess.Popen:
    return subprocess.Popen(argv, preexec_fn=_die_with_parent, env=env)


def _gateway(args) -> tuple[list[str], dict, str]:
    """The gateway's command, environment (its token) and the dashboard URL to print."""
    import os
    import secrets

    from service.gateway.main import dashboard_url, parse_hostport

    host, port = parse_hostport(args.api)
    cmd = [sys.executable, "-m", "service.cli", "gateway", "--api", args.api, "--connect", args.endpoint]
    env = dict(os.environ)
    if args.token_file:
        cmd += ["--token-file", args.token_file]
        return cmd, env, dashboard_url(host, port) + " (token from " + args.token_file + ")"
    token = env.get("VDM_API_TOKEN") or secrets.token_urlsafe(24)
    env["VDM_API_TOKEN"] = token
    return cmd, env, dashboard_url(host, port, token)


def _telemetry_cmd(args) -> list[str] | None:
    """``vdm telemetry`` for the node (``--rerun``, ``--record``), or None if both are off."""
    record = None if args.record in (None, "off") else args.record
    if args.rerun == ["off"] and record is None:
        return None
    cmd = [sys.executable, "-m", "service.cli", "telemetry", "--rig", args.rig, "--connect", args.endpoint,
           "--listen", "tcp/127.0.0.1:0", "--rerun", *args.rerun]
    return cmd + (["--record", record] if record else [])


def main_serve(args) -> int:
    node_cmd = [
        sys.executable,
        "-m",
        "service.cli",
        "node",
        "--rig",
        args.rig,
        "--profile",
        args.profile,
        "--listen",
        args.endpoint,
        "--driver",
        args.driver,
    ]
    children = {"node": spawn(node_cmd)}
    print(
        f"vdm serve: node (rig {args.rig}) on zenoh {args.endpoint}, keys vdm/@v1/{args.rig}/**", flush=True
    )
    if args.api != "off":
        gw_cmd, gw_env, url = _gateway(args)
        children["gateway"] = spawn(gw_cmd, gw_env)
        print(f"vdm serve: dashboard {url}", flush=True)
    tel_cmd = _telemetry_cmd(args)
    if tel_cmd:
        children["telemetry"] = spawn(tel_cmd)
        print(f"vdm serve: telemetry (Rerun {' '.join(args.rerun)}, runs in {args.record}); viewer link and "
              f"runs on vdm/@v1/{args.rig}/telemetry", flush=True)
    print("vdm serve: try `uv run vdm listen --stats` in another shell; Ctrl-C stops everything", flush=True)
    stop = {"flag": False}

    def _stop(signum, frame):
        stop["flag"] = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    end = None if args.duration is None else time.monotonic() + args.duration
    rc = 0
    while not stop["flag"]:
        for name, proc in children.items():
            code = proc.poll()
            if code is not None:
                print(f"vdm serve: {name} exited with {code}; stopping", file=sys.stderr, flush=True)
                stop["flag"] = True
                rc = code or 1
        if end is not None and time.monotonic() >= end:
            break
        time.sleep(0.1)
    for proc in children.values():
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
    for proc in children.values():
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
    print("vdm serve: stopped", flush=True)
    return rc
