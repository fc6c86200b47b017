"""Child process that serves a GGUF model with xllamacpp on 127.0.0.1 (see local_server).

``python -m dovsg.planning.llama_serve --model M.gguf --port P [--ctx N] [--threads T]``

The server lives in this process's background thread; the process exits when its standard
input closes (the parent ended or called stop) or on SIGTERM/SIGINT, so no server outlives
the planner that started it.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="dovsg.planning.llama_serve")
    parser.add_argument("--model", required=True)
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--ctx", type=int, default=4096)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args(argv)

    import xllamacpp

    params = xllamacpp.CommonParams()
    params.model.path = args.model
    params.n_ctx = args.ctx
    params.n_parallel = 1
    params.hostnames = ["127.0.0.1"]  # loopback only
    params.port = args.port
    params.cpuparams.n_threads = args.threads
    params.cpuparams_batch.n_threads = args.threads
    server = xllamacpp.Server(params)

    done = threading.Event()

    def _stop(*_: object) -> None:
        done.set()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)

    def _watch_stdin() -> None:
        sys.stdin.read()  # returns at EOF: the parent is gone or wants us to stop
        done.set()

    threading.Thread(target=_watch_stdin, daemon=True).start()
    print(f"listening {server.listening_address}", flush=True)
    done.wait()
    del server  # the destructor stops the HTTP loop and frees the model
    return 0


if __name__ == "__main__":
    sys.exit(main())
