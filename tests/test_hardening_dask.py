"""Hardening table, dask family: ``--scheduler tcp://HOST:PORT`` at a port that is no Dask
scheduler (a silent listener, an HTTP server, a peer sending garbage, a peer that closes at
once) is refused in a few seconds with one line and exit 2 (issue 27: ``distributed.Client``
hung forever, or died allocating 3.07 EiB).  The listeners are threads of the test process on
127.0.0.1, closed when the case ends."""

from __future__ import annotations

import contextlib
import io
import socket
import threading
import time

import pytest
from _hardening import Case, assert_clean, params

from fracctl.execution.dask import DaskExecutor

TIMEOUT = 2.0


@contextlib.contextmanager
def listener(mode: str):
    """A TCP server on 127.0.0.1 that answers every connection as ``mode`` says."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    srv.settimeout(0.2)
    stop = threading.Event()
    held: list[socket.socket] = []

    def serve():
        while not stop.is_set():
            try:
                conn, _ = srv.accept()
            except OSError:
                continue
            held.append(conn)
            with contextlib.suppress(OSError):
                if mode == "garbage":
                    conn.sendall(b"HTTP/1.1 200 OK\r\n\r\n" * 64)
                elif mode == "small-garbage":
                    conn.sendall(b"\x10" + b"\x00" * 7 + b"\xff" * 16)
                elif mode == "http":
                    conn.settimeout(1.0)
                    conn.recv(1024)
                    conn.sendall(b"HTTP/1.0 400 Bad Request\r\n\r\n")
                elif mode == "close":
                    conn.close()

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    try:
        yield f"tcp://127.0.0.1:{srv.getsockname()[1]}"
    finally:
        stop.set()
        th.join(2)
        for c in held:
            c.close()
        srv.close()


def _connect(mode: str):
    def api(tmp):
        with listener(mode) as address:
            DaskExecutor(address, connect_timeout=TIMEOUT).connect()

    return api


def _cli(mode: str):
    def api(tmp):
        from fracctl.cli import main

        err = io.StringIO()
        with listener(mode) as address, contextlib.redirect_stderr(err), \
                contextlib.redirect_stdout(io.StringIO()):
            t0 = time.perf_counter()
            code = main(["robust", "paper-sim2", "--samples", "2", "--no-figures",
                         "--no-progress", "--scheduler", address, "--connect-timeout",
                         str(TIMEOUT), "--out", str(tmp / "r")])
            took = time.perf_counter() - t0
        lines = [ln for ln in err.getvalue().splitlines() if ln.strip()]
        assert code == 2 and len(lines) == 1, (code, err.getvalue())
        assert "Dask scheduler" in lines[0] and "Traceback" not in err.getvalue()
        assert took < 5 * (TIMEOUT + 1), took
        assert not (tmp / "r").exists()
        return code

    return api


MODES = ("silent", "garbage", "small-garbage", "http", "close")
CASES = [Case(f"connect-{m}", api=_connect(m), max_s=TIMEOUT + 1) for m in MODES] + [
    Case(f"cli-{m}", api=_cli(m), codes=(0,), timeout=60) for m in ("silent", "garbage")
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    res = assert_clean(case, tmp_path)
    if case.id.startswith("connect-"):
        assert "Dask scheduler" in res.err
