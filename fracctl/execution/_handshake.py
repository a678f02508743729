"""Check that ``tcp://HOST:PORT`` is a Dask scheduler before ``distributed.Client`` connects.

``distributed.Client(address, timeout=T)`` bounds the TCP connect by T, but not the handshake
that follows: a port held by another server (an HTTP server, a silent listener) leaves it
waiting forever, and a peer that sends garbage makes it allocate whatever length the first 8
bytes say (3.07 EiB for ``"HTTP/1.1"``).  A Dask server writes its handshake (a small msgpack
message framed by a uint64 length) as soon as it accepts a connection, so
:func:`probe_scheduler` connects, reads that message under the same deadline, bounds its length
and decodes it; anything else is a :class:`~fracctl.errors.ConfigError` within the timeout.
"""

from __future__ import annotations

import socket
import struct
import time

from ..errors import ConfigError

__all__ = ["probe_scheduler", "MAX_HANDSHAKE_BYTES"]

#: largest first message accepted from a scheduler (its handshake is about 100 bytes)
MAX_HANDSHAKE_BYTES = 1 << 20


def probe_scheduler(address: str, timeout: float) -> None:
    """Raise ConfigError unless ``address`` answers with a Dask handshake within ``timeout`` s.

    ``tls://`` addresses are only connected to (their handshake is encrypted and is checked
    by ``distributed`` itself once the TLS session exists).
    """
    scheme, _, rest = address.partition("://")
    host, _, port = rest.rpartition(":")
    deadline = time.monotonic() + timeout

    def fail(why: str) -> ConfigError:
        return ConfigError(f"cannot reach Dask scheduler at {address}: {why}")

    try:
        sock = socket.create_connection((host, int(port)), timeout=timeout)
    except OSError as exc:
        raise fail(f"{exc.strerror or exc} (connect timeout {timeout:g} s)") from None
    with sock:
        if scheme != "tcp":
            return
        head = _recv(sock, 8, deadline)
        if head is None:
            raise fail(f"no Dask handshake within {timeout:g} s (is it a Dask scheduler?)")
        (size,) = struct.unpack("<Q", head)
        if size > MAX_HANDSHAKE_BYTES:
            raise fail(f"the peer is not a Dask scheduler (its first message claims {size} "
                       f"bytes; a handshake is at most {MAX_HANDSHAKE_BYTES})")
        body = _recv(sock, size, deadline)
        if body is None or not _is_handshake(body):
            raise fail("the peer is not a Dask scheduler (no valid handshake within "
                       f"{timeout:g} s)")


def _recv(sock: socket.socket, n: int, deadline: float) -> bytes | None:
    """``n`` bytes before ``deadline`` (None: timed out or closed first)."""
    chunks, got = [], 0
    while got < n:
        left = deadline - time.monotonic()
        if left <= 0:
            return None
        sock.settimeout(left)
        try:
            chunk = sock.recv(min(n - got, 1 << 16))
        except OSError:
            return None
        if not chunk:
            return None
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def _is_handshake(body: bytes) -> bool:
    """True when ``body`` decodes as a Dask handshake (a dict naming the Python version)."""
    try:
        from distributed.protocol.core import loads
        from distributed.protocol.utils import unpack_frames

        msg = loads(unpack_frames(body), deserialize=False)
    except Exception:  # noqa: BLE001 - any garbage is "not a scheduler"
        return False
    return isinstance(msg, dict) and "python" in msg
