"""``motif-rl serve``: a trained policy behind a ZeroMQ socket, for robots outside the simulator.

    codec        msgpack with numpy arrays as {"__ndarray__", dtype, shape, bytes} maps
    observation  the wire observation: keys, dtypes, shapes, checks with errors that say the fix
    policy       ServedPolicy: one observation -> one action chunk (T, A), as `motif-rl eval` plans
    server       PolicyServer: REQ/REP, error replies, loopback unless told otherwise
    client       PolicyClient: info(), act(obs) -> (T, A), timeouts
    check        `motif-rl serve --check`: one simulated episode through server and client

Attributes load lazily: ``import motif_rl.serve`` (the CLI does) imports neither torch nor zmq.
"""

from importlib import import_module

_EXPORTS = {
    "PolicyClient": "motif_rl.serve.client",
    "ServerError": "motif_rl.serve.client",
    "ServerTimeout": "motif_rl.serve.client",
    "PolicyServer": "motif_rl.serve.server",
    "ServedPolicy": "motif_rl.serve.policy",
    "load_served_policy": "motif_rl.serve.policy",
    "serve_actor": "motif_rl.serve.policy",
    "ObservationError": "motif_rl.serve.observation",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'motif_rl.serve' has no attribute {name!r}")
