"""``python -m buvc``: the command line."""

import signal

if __name__ == "__main__":
    # Until buvc.cli.main installs its own handling, a Ctrl-C or SIGTERM (a swarm's
    # children are stopped so while they start) ends the process with buvc's one line
    # and the usual status, instead of the traceback of whatever was being imported.
    def _early(signum: int, frame: object) -> None:
        import sys

        print("buvc: interrupted", file=sys.stderr, flush=True)
        raise SystemExit(128 + signum)

    for _s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(_s, _early)

    from buvc.cli import main

    raise SystemExit(main())
