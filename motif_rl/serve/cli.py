"""``motif-rl serve --policy DIR --robot NAME [--host 127.0.0.1] [--port 5555] [--check]``.

Imports only argparse and the stdlib at module level; handlers import the rest.
"""

from __future__ import annotations

import signal
import sys

DESCRIPTION = (
    "serve a trained policy to a robot over ZeroMQ (msgpack observations in, action chunks out; "
    "docs/serving.md)"
)


def cmd_serve(args) -> int:
    from motif_rl.checkpoint import CheckpointError
    from motif_rl.eval.policies import PolicyError
    from motif_rl.serve.policy import NotServableError, load_served_policy
    from motif_rl.serve.server import PolicyServer

    try:
        policy = load_served_policy(args.policy, args.robot)
    except (PolicyError, NotServableError, CheckpointError, ValueError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyError as err:
        print(f"error: {err.args[0]}", file=sys.stderr)
        return 2
    shape = f"({policy.chunk_size}, {policy.action_dim})"
    print(
        f"[serve] {args.policy} for {args.robot}: chunks {shape}, execute {policy.n_action_steps} "
        f"per chunk; reads {', '.join(f.describe() for f in policy.fields.values())} + robot",
        flush=True,
    )
    if args.check:
        return _check(args, policy)
    server = PolicyServer(policy, args.host, args.port)
    try:
        server.start()
    except OSError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    where = "loopback only" if args.host in ("127.0.0.1", "localhost", "::1") else "NOT loopback"
    print(f"[serve] listening on {server.address} ({where}); Ctrl-C stops", flush=True)
    signal.signal(signal.SIGTERM, lambda *_: server.stop())  # `kill`, systemd: stop cleanly
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
    print(f"[serve] stopped after {server.requests} requests ({server.errors} errors)")
    return 0


def _check(args, policy) -> int:
    from motif_rl.serve.check import default_task, run_check
    from motif_rl.serve.client import ServerError, ServerTimeout

    task = args.task or default_task(args.policy, args.robot)
    try:
        result = run_check(policy, task, seed=args.seed, timeout_s=args.timeout)
    except (ServerError, ServerTimeout) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(result.summary())
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("serve", help=DESCRIPTION, description=DESCRIPTION)
    p.add_argument(
        "--policy",
        required=True,
        help="a policy checkpoint directory (stage 'policy' or 'diffusion_policy', or a run's "
        "stage folder) or 'hold'",
    )
    p.add_argument("--robot", required=True, help="the robot the observations come from")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default 127.0.0.1, loopback only; 0.0.0.0 = every interface, "
        "announced with a warning)",
    )
    p.add_argument("--port", type=int, default=5555, help="TCP port (default 5555)")
    p.add_argument(
        "--check",
        action="store_true",
        help="start the server in-process, run one simulated episode through the client, print "
        "success and per-chunk latency, exit",
    )
    p.add_argument(
        "--task",
        default=None,
        help="--check: the task (default: the first the policy was trained on for --robot)",
    )
    p.add_argument("--seed", type=int, default=0, help="--check: evaluation seed base")
    p.add_argument(
        "--timeout", type=float, default=60.0, help="--check: client timeout per request, s"
    )
    p.set_defaults(func=cmd_serve)
