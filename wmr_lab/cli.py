"""The ``wmr-lab`` command: ``serve``, ``check``, ``reproduce``, ``demo``, ``bench``.

``python serve.py [options]`` is the same as ``wmr-lab serve [options]``. A mistake the user
made (a typo in a demo, an unknown lesson, a bad value) prints one line that says where and
what, with the nearest valid name, and exits with 2; ``--debug`` shows the traceback too.
"""

from __future__ import annotations

import argparse
import ipaddress
import logging
import signal
import socket
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from wmr_lab.physics.errors import LabError


def _where(exc: BaseException, source: str | None) -> str:
    """``lessons/demos/x.py:12: `` for the deepest frame of ``source`` in the traceback."""
    if not source:
        return ""
    want = Path(source).resolve()
    frames = [
        f for f in traceback.extract_tb(exc.__traceback__) if Path(f.filename).resolve() == want
    ]
    if not frames:
        return f"{source}: "
    try:
        shown = want.relative_to(Path.cwd())
    except ValueError:
        shown = want
    return f"{shown}:{frames[-1].lineno}: "


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _network_mode(host: str) -> bool:
    """Anything but the default local addresses is treated as a classroom network: warning and
    token. (127.0.0.2 and other loopback aliases count as "network", so tests can exercise it.)"""
    return host not in ("127.0.0.1", "localhost", "::1")


def serve(argv: list[str]) -> int:
    from wmr_lab.lab import registry

    parser = argparse.ArgumentParser(prog="wmr-lab serve", description="Serve WMR Lab locally.")
    parser.add_argument("--host", default="127.0.0.1", help="bind address (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8000, help="index and HTTP API port")
    parser.add_argument(
        "--viser-port", type=int, default=None, help="deprecated and ignored (one port now)"
    )
    parser.add_argument(
        "--lesson", default=None, help="lesson a new browser opens on (/lab redirects there)"
    )
    args = parser.parse_args(argv)

    lessons = registry.all_lessons()
    ids = [lesson.id for lesson in lessons]
    if args.lesson is not None:
        registry.get(args.lesson)  # an unknown id: one line naming the nearest known one
    t0 = time.perf_counter()
    import uvicorn

    from wmr_lab.serve import hosts
    from wmr_lab.serve.live import Lab
    from wmr_lab.serve.web import create_app

    if args.host.startswith("[") and args.host.endswith("]"):
        args.host = args.host[1:-1]  # --host [::1]
    if not hosts.bindable(args.host, 0):  # IPv4 or IPv6
        print(
            f"wmr-lab: {args.host} is not an address of this machine; choose another with --host",
            file=sys.stderr,
        )
        return 2
    # every port clash is caught here, before anything is printed: the socket is bound now and
    # held (uvicorn serves on it), so neither the viewers' internal ports nor anything else can
    # take it from here on
    try:
        listener = _listen(args.host, args.port)
    except OSError:
        print(
            f"wmr-lab: port {args.port} (index and API) is already in use; "
            "choose another with --port",
            file=sys.stderr,
        )
        return 2
    token = None
    join_code = None
    allowed_hosts = None
    if args.viser_port is not None:
        print(
            "wmr-lab: --viser-port is deprecated and ignored: the viewers are served on --port "
            "(/lessons/ID/), their internal ports are chosen by the OS",
            file=sys.stderr,
        )
    if _network_mode(args.host):
        import secrets

        token = secrets.token_urlsafe(16)
        join_code = secrets.token_urlsafe(6)
        print(
            f"WARNING: binding to {args.host}: the lab is reachable from the network. Students "
            "join with the class link below; the instructor logs in once with the login link "
            "(keep it private); anyone else gets a page asking for the class link. Plain HTTP: "
            "cookies and the token travel in clear on the LAN (see the README's Security section).",
            file=sys.stderr,
        )
    # Host must name this lab (DNS rebinding): on 0.0.0.0 / ::, any of the machine's addresses
    allowed_hosts = hosts.allowed_hosts(args.host, args.port)
    shown = hosts.public_host(args.host)  # the LAN address on 0.0.0.0; [::1] for ::1
    lab = Lab(host=args.host, lessons=lessons, public_host=shown)
    lab.base_url = f"http://{shown}:{args.port}"
    lab.start()
    app = create_app(
        lab,
        default_lesson=args.lesson,
        token=token,
        allowed_hosts=allowed_hosts,
        join_code=join_code,
    )
    print(f"WMR Lab index:  http://{shown}:{args.port}/")
    first = args.lesson or ids[0]
    print(f"Open a lesson:  http://{shown}:{args.port}/lab  (→ {lab.viewer_url(first)})")
    for lesson in lessons:
        print(f"  {lesson.id:<14} {lab.viewer_url(lesson.id)}")
    print(f"API docs:       http://{shown}:{args.port}/docs")
    if token is not None:
        print(f"Class link (for students):      http://{shown}:{args.port}/join/{join_code}")
        print(f"Instructor login (keep private): http://{shown}:{args.port}/login?token={token}")
        print(f"Instructor token (keep it private): {token}")
        print(f"  e.g. wmr-lab demo icr-tour --url http://{shown}:{args.port} --token {token}")
    config = uvicorn.Config(
        app,
        host=args.host,
        port=args.port,
        log_level="warning",
        timeout_graceful_shutdown=0.5,  # type: ignore[arg-type]  # uvicorn takes a float
        lifespan="on",
        ws_max_size=1 << 20,  # a viewer's websocket message: 1 MiB at most (viser's are small)
    )
    server = uvicorn.Server(config)
    orig_startup = server.startup

    async def startup(sockets=None):  # report readiness once uvicorn is listening
        await orig_startup(sockets=sockets)
        print(f"Ready in {time.perf_counter() - t0:.2f} s. Ctrl-C stops the lab.", flush=True)

    server.startup = startup  # type: ignore[method-assign]  # wrapped to print "Ready"
    orig_shutdown = server.shutdown

    async def shutdown(sockets=None):  # pending long-polls answer 503 within the grace period
        app.state.shutting_down.set()
        await orig_shutdown(sockets=sockets)

    server.shutdown = shutdown  # type: ignore[method-assign]  # wrapped to end long-polls

    def _on_sigterm(_signum: int, _frame: object) -> None:
        # uvicorn handles SIGTERM itself while it runs (graceful shutdown), restores this
        # handler afterwards and re-raises the signal: exit cleanly instead of dying by it.
        raise SystemExit(0)

    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        server.run(sockets=[listener])
    except KeyboardInterrupt:  # Ctrl-C: uvicorn has shut down gracefully and re-raised it
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        lab.stop()
        listener.close()
    return 0


def _listen(host: str, port: int) -> socket.socket:
    """The index/API's listening socket, bound now (uvicorn serves on it), so a clash shows
    before any URL is printed. ``::`` listens on IPv4 too."""
    from wmr_lab.serve import hosts

    family = hosts.family_of(host)
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if family == socket.AF_INET6:
            sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 0 if host == "::" else 1)
        sock.bind((host, port))
        sock.listen(2048)
    except OSError:
        sock.close()
        raise
    return sock


def check(argv: list[str]) -> int:
    from wmr_lab.lab.checks import format_table, run_checks

    parser = argparse.ArgumentParser(prog="wmr-lab check", description="Run lesson checks.")
    parser.add_argument("lesson", nargs="?", default=None, help="one lesson id (default: all)")
    args = parser.parse_args(argv)
    rows = run_checks(args.lesson)
    print(format_table(rows))
    failed = [r for r in rows if not r.passed]
    print(f"{len(rows) - len(failed)} passed, {len(failed)} failed")
    return 1 if failed else 0


def reproduce(argv: list[str]) -> int:
    from wmr_lab.physics import reproduce as rep

    return rep.main(argv)


def demo(argv: list[str]) -> int:
    from wmr_lab.lab import demo as demos

    parser = argparse.ArgumentParser(prog="wmr-lab demo", description="Run a lesson demo.")
    parser.add_argument("file", help="a demo file (e.g. lessons/demos/icr_tour.py) or a name")
    parser.add_argument("--headless", action="store_true", help="run without a browser, fast")
    parser.add_argument("--url", default="http://127.0.0.1:8000", help="the live lab's index URL")
    parser.add_argument("--token", default=None, help="access token of a lab on the network")
    args = parser.parse_args(argv)
    try:
        reg = demos.registered()
        module = reg[args.file] if args.file in reg else demos.load_file(args.file)
    except ValueError as exc:
        print(f"wmr-lab: {exc}", file=sys.stderr)
        return 2
    source = getattr(module, "__file__", None)
    try:
        if args.headless:
            run, d = demos.run_headless(module)
            for line in d.log:
                print(line)
            print(f"demo finished at t = {run.t:.2f} s; readouts:")
            for k, val in run.readouts().items():
                print(f"  {k} = {val}")
            return 0
        driver = demos.HttpDriver(args.url, module.LESSON, token=args.token)
        driver._call("PUT", driver._l("/presenter"), {"on": True})
        d = demos.Demo(driver, module.LESSON)
        module.run(d)
    except (LabError, OSError, ValueError) as exc:
        if _DEBUG:
            raise
        print(f"wmr-lab: {_where(exc, source)}demo failed: {exc}", file=sys.stderr)
        return 1
    for line in d.log:
        print(line)
    return 0


def export(argv: list[str]) -> int:
    """``wmr-lab export LESSON [--set NAME=VALUE ...] [--seconds S] [--out FILE.html]`` or
    ``wmr-lab export --demo FILE [--out FILE.html]``: one self-contained HTML file of a run."""
    from wmr_lab.lab import demo as demos
    from wmr_lab.lab import registry
    from wmr_lab.view import export as ex

    parser = argparse.ArgumentParser(
        prog="wmr-lab export",
        description="Write one self-contained HTML file that replays a run (no server needed).",
    )
    parser.add_argument("lesson", nargs="?", default=None, help="a lesson id")
    parser.add_argument("--demo", default=None, help="a demo file or name (the whole demo)")
    parser.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE", help="a parameter (SI units)"
    )
    parser.add_argument(
        "--seconds",
        type=float,
        default=20.0,
        help=f"simulated seconds to record (default 20, at most {ex.MAX_SECONDS:g})",
    )
    parser.add_argument("--out", default=None, help="the HTML file (default LESSON.html)")
    args = parser.parse_args(argv)
    if (args.lesson is None) == (args.demo is None):
        print("wmr-lab export: give a lesson id or --demo FILE (one of them)", file=sys.stderr)
        return 2
    if args.demo is not None:
        reg = demos.registered()
        module = reg[args.demo] if args.demo in reg else demos.load_file(args.demo)
        out = Path(args.out or f"{Path(str(args.demo)).stem.replace('_', '-')}.html")
        make = lambda: ex.export_demo(module)  # noqa: E731
    else:
        lesson = registry.get(args.lesson)  # an unknown id: the lab's own message
        params: dict[str, Any] = {}
        for item in args.set:
            name, sep, value = item.partition("=")
            if not sep:
                print(f"wmr-lab export: --set wants NAME=VALUE; got {item!r}", file=sys.stderr)
                return 2
            params[name.strip()] = _cli_value(lesson.param(name.strip()).kind, value.strip())
        lesson.validate(params)
        if not (0 < args.seconds <= ex.MAX_SECONDS):
            print(
                f"wmr-lab export: --seconds must be in (0, {ex.MAX_SECONDS:g}]; got {args.seconds:g}",
                file=sys.stderr,
            )
            return 2
        out = Path(args.out or f"{lesson.id}.html")
        make = lambda: ex.export_lesson(lesson.id, params, args.seconds)  # noqa: E731
    if out.parent and not out.parent.exists():
        print(f"wmr-lab export: cannot write {out}: no folder {out.parent}", file=sys.stderr)
        return 2
    started = time.perf_counter()
    text = make()
    try:
        out.write_text(text, encoding="utf-8")
    except OSError as exc:
        print(f"wmr-lab export: cannot write {out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    took = time.perf_counter() - started
    print(f"wrote {out} ({len(text.encode()) / 1e6:.2f} MB, {took:.1f} s)")
    return 0


def _cli_value(kind: str, text: str) -> Any:
    """A ``--set`` value as its parameter wants it (validation names the range)."""
    if kind == "bool":
        return text.lower() in ("1", "true", "yes", "on")
    if kind == "choice":
        return text
    try:
        return float(text)
    except ValueError:
        return text  # the parameter's validation says what it wants


def bench(argv: list[str]) -> int:
    from wmr_lab.tools import bench as benchmark

    return benchmark.main(argv)


COMMANDS = {
    "serve": serve,
    "check": check,
    "reproduce": reproduce,
    "demo": demo,
    "bench": bench,
    "export": export,
}


_DEBUG = False


def main(argv: list[str] | None = None) -> int:
    global _DEBUG
    argv = list(sys.argv[1:] if argv is None else argv)
    _DEBUG = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    if not argv or argv[0] in ("-h", "--help"):
        print("usage: wmr-lab {" + ",".join(COMMANDS) + "} [options] [--debug]")
        return 0 if argv else 2
    cmd, rest = argv[0], argv[1:]
    if cmd not in COMMANDS:
        from wmr_lab.physics.errors import did_you_mean

        hint = did_you_mean(cmd, COMMANDS)
        print(
            f"wmr-lab: unknown command {cmd!r}{hint}; one of {', '.join(COMMANDS)}", file=sys.stderr
        )
        return 2
    try:
        return COMMANDS[cmd](rest)
    except LabError as exc:
        if _DEBUG:
            raise
        print(f"wmr-lab: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
