"""``PolicyClient``: the robot side of ``motif-rl serve`` (needs pyzmq, msgpack and numpy only).

    client = PolicyClient("tcp://127.0.0.1:5555")
    info = client.info()            # robot, chunk_size T, action_dim A, n_action_steps, obs keys
    chunk = client.act(obs)         # (T, A) float32: execute chunk[:info["n_action_steps"]]

Every call waits at most ``timeout_s``; no reply in time raises :class:`ServerTimeout` (and the
socket is rebuilt, so the next call can succeed); an error reply raises :class:`ServerError`
with the server's message.
"""

from __future__ import annotations

import numpy as np
import zmq

from motif_rl.serve import codec


class ServerError(RuntimeError):
    """The server answered with an error (its message names the problem and the fix)."""


class ServerTimeout(TimeoutError):
    """No reply within the client's timeout."""


def _to_wire(value):
    if hasattr(value, "detach") and hasattr(value, "numpy"):  # a torch tensor, without torch
        return value.detach().cpu().numpy()
    return value


class PolicyClient:
    """REQ socket to a policy server at ``address`` (``tcp://host:port``)."""

    def __init__(self, address: str = "tcp://127.0.0.1:5555", timeout_s: float = 10.0):
        self.address, self.timeout_s = address, float(timeout_s)
        self._ctx = zmq.Context()
        self._sock: zmq.Socket | None = None
        self._connect()

    def _connect(self) -> None:
        if self._sock is not None:
            self._sock.close(linger=0)
        ms = max(1, int(self.timeout_s * 1e3))
        self._sock = self._ctx.socket(zmq.REQ)
        for opt, val in ((zmq.LINGER, 0), (zmq.RCVTIMEO, ms), (zmq.SNDTIMEO, ms)):
            self._sock.setsockopt(opt, val)
        if self.address.startswith("tcp://["):
            self._sock.setsockopt(zmq.IPV6, 1)
        try:
            self._sock.connect(self.address)
        except zmq.ZMQError as err:
            raise ValueError(
                f"cannot connect to {self.address!r} ({err}); give the server's address as "
                "tcp://HOST:PORT, e.g. tcp://127.0.0.1:5555"
            ) from None

    def request(self, message: dict) -> dict:
        """Send one request map, return the reply map (ServerError / ServerTimeout)."""
        try:
            self._sock.send(codec.encode(message))
            reply = codec.decode(self._sock.recv())
        except zmq.Again:
            self._connect()  # a REQ socket that missed its reply cannot send again
            raise ServerTimeout(
                f"no reply from {self.address} within {self.timeout_s:g} s: is `motif-rl serve` "
                "running there (same host and --port), and is the policy still loading? Raise "
                "timeout_s for a slow first request"
            ) from None
        if isinstance(reply, dict) and "error" in reply:
            raise ServerError(f"{self.address}: {reply['error']}")
        return reply

    def info(self) -> dict:
        """robot, chunk_size, action_dim, n_action_steps, observation (key -> dtype, shape), ..."""
        return self.request({"cmd": "info"})

    def act(self, obs: dict) -> np.ndarray:
        """The action chunk (T, A) float32 for one observation (see ``info()['observation']``)."""
        reply = self.request({"cmd": "act", "obs": {k: _to_wire(v) for k, v in obs.items()}})
        return np.asarray(reply["action"], dtype=np.float32)

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close(linger=0)
            self._sock = None
        self._ctx.term()

    def __enter__(self) -> PolicyClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
