"""``motif-rl serve``: a ZeroMQ REP socket that answers observations with action chunks.

Requests and replies are msgpack maps (``motif_rl.serve.codec``)::

    {"cmd": "info"}               -> {"robot", "chunk_size", "action_dim", "n_action_steps",
                                      "observation": {key: {dtype, shape, help}}, "policy", ...}
    {"cmd": "act", "obs": {...}}  -> {"action": (T, A) float32 array, "n_action_steps": k,
                                      "server_ms": planning time}
    anything wrong                -> {"error": "<the problem and the fix>", "type": "<kind>"}

One request at a time (REQ/REP); a bad request gets its error reply and the server goes on with
the next one. It binds to 127.0.0.1 unless told otherwise; any other address is announced with a
warning (there is no authentication: whoever reaches the port commands the robot).
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable

import zmq

from motif_rl.serve import codec
from motif_rl.serve.observation import ObservationError
from motif_rl.serve.policy import ServedPolicy

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 5555
LOOPBACK = ("127.0.0.1", "localhost", "::1")
COMMANDS = ("info", "act")


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


class PolicyServer:
    """Serves ``policy`` on ``tcp://host:port`` (port 0: a free port, see :attr:`port`).

    ``start()`` binds; ``serve_forever()`` answers until ``stop()``; ``handle(bytes) -> bytes``
    is one request without the socket. As a context manager it serves in a background thread.
    """

    def __init__(
        self,
        policy: ServedPolicy,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        log: Callable[[str], None] = _log,
    ):
        self.policy, self.host, self.port, self.log = policy, host, port, log
        self.requests = self.errors = 0
        self._ctx: zmq.Context | None = None
        self._sock: zmq.Socket | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def address(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"tcp://{host}:{self.port}"

    def start(self) -> PolicyServer:
        """Bind the socket (announcing a non-loopback address)."""
        if self.host not in LOOPBACK:
            self.log(
                f"[serve] WARNING: binding to {self.host}, not loopback: any machine that reaches "
                "this address can command the robot (no authentication). Bind to 127.0.0.1 and "
                "tunnel (ssh -L) unless the network is trusted"
            )
        self._ctx = zmq.Context()
        self._sock = self._ctx.socket(zmq.REP)
        self._sock.setsockopt(zmq.LINGER, 0)
        if ":" in self.host:
            self._sock.setsockopt(zmq.IPV6, 1)
        where = f"tcp://[{self.host}]" if ":" in self.host else f"tcp://{self.host}"
        try:
            if self.port == 0:
                self.port = self._sock.bind_to_random_port(where)
            else:
                self._sock.bind(f"{where}:{self.port}")
        except zmq.ZMQError as err:
            self.close()
            raise OSError(
                f"cannot bind {where}:{self.port} ({err}): another server on that port? choose "
                "another with --port"
            ) from None
        return self

    def handle(self, message: bytes) -> bytes:
        """The reply to one request (never raises: errors become ``{"error": ...}`` replies)."""
        self.requests += 1
        try:
            reply = self._answer(codec.decode(message))
        except (codec.CodecError, ObservationError, _RequestError) as err:
            return self._error(err)
        except Exception as err:  # the policy itself failed (NaN actions, ...): report, go on
            return self._error(err, prefix="the policy failed on this observation: ")
        return codec.encode(reply)

    def _answer(self, request) -> dict:
        if not isinstance(request, dict) or request.get("cmd") not in COMMANDS:
            got = request.get("cmd") if isinstance(request, dict) else type(request).__name__
            raise _RequestError(
                f"unknown request {got!r}: send {{'cmd': 'info'}} or {{'cmd': 'act', 'obs': "
                "{...}} (motif_rl.serve.PolicyClient does)"
            )
        if request["cmd"] == "info":
            return self.policy.info()
        if "obs" not in request:
            raise _RequestError("an 'act' request needs 'obs': the observation map")
        t0 = time.perf_counter()
        chunk = self.policy.act(request["obs"])
        return {
            "action": chunk,
            "n_action_steps": self.policy.n_action_steps,
            "server_ms": (time.perf_counter() - t0) * 1e3,
        }

    def _error(self, err: Exception, prefix: str = "") -> bytes:
        self.errors += 1
        msg = f"{prefix}{err}"
        self.log(f"[serve] request {self.requests}: error: {msg}")
        return codec.encode({"error": msg, "type": type(err).__name__})

    def serve_forever(self, poll_ms: int = 100) -> None:
        """Answer requests until :meth:`stop` (or Ctrl-C in the caller)."""
        if self._sock is None:
            self.start()
        sock = self._sock
        while not self._stop.is_set():
            if not sock.poll(poll_ms, zmq.POLLIN):
                continue
            message = sock.recv()
            sock.send(self.handle(message))

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None

    def close(self) -> None:
        self.stop()
        if self._sock is not None:
            self._sock.close(linger=0)
            self._sock = None
        if self._ctx is not None:
            self._ctx.term()
            self._ctx = None

    # -- background thread (tests, --check, benchmarks) ------------------------------------
    def __enter__(self) -> PolicyServer:
        if self._sock is None:
            self.start()
        self._stop.clear()
        self._thread = threading.Thread(target=self.serve_forever, name="motif-serve", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _RequestError(ValueError):
    """A well-formed message that is not a request."""
