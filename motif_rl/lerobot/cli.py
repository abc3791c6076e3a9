"""``motif-rl data export-lerobot DIR --out OUT`` and ``motif-rl data import-lerobot SRC --robot
NAME --out DIR`` (docs/datasets.md, "LeRobot datasets"). Imports only argparse at module level."""

from __future__ import annotations

import sys


def _kv(words: list[str], option: str) -> dict[str, str]:
    out = {}
    for w in words:
        key, sep, value = w.partition("=")
        if not sep or not key or not value:
            raise ValueError(f"{option} {w!r}: expected KEY=VALUE")
        out[key] = value
    return out


def cmd_export(args) -> int:
    from motif_rl.data.trajectory_file import DataFormatError
    from motif_rl.lerobot.export import export_lerobot
    from motif_rl.lerobot.schema import LeRobotFormatError

    robots = [r.strip() for r in args.robots.split(",") if r.strip()] if args.robots else None
    try:
        done = export_lerobot(args.dataset, args.out, robots=robots, fps=args.fps)
    except (DataFormatError, LeRobotFormatError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    for s in done:
        cams = f", videos: {', '.join(s.cameras)}" if s.cameras else ""
        print(
            f"[data] {s.robot}: {s.episodes} episodes, {s.frames} frames, tasks "
            f"{', '.join(s.tasks)}{cams} -> {s.root}"
        )
    return 0


def cmd_import(args) -> int:
    from motif_rl.data.trajectory_file import DataFormatError
    from motif_rl.lerobot.importer import ImportOptions, import_lerobot
    from motif_rl.lerobot.schema import LeRobotFormatError

    try:
        opts = ImportOptions(
            state_key=args.state_key,
            action_key=args.action_key,
            tcp_key=args.tcp_key,
            env_state_key=args.env_state_key,
            urdf=args.urdf,
            tcp_link=args.tcp_link,
            task=args.task,
            joints=args.joints,
            cameras=_kv(args.camera, "--camera"),
        )
        s = import_lerobot(args.src, args.robot, args.out, opts)
    except (DataFormatError, LeRobotFormatError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    pairs = ", ".join(f"{s.robot}/{t} ({n})" for t, n in s.pairs.items())
    print(f"[data] imported {pairs} -> {s.out}")
    if s.data_only:
        print(
            f"[data] {s.robot} is a new data-only robot (no simulator): {s.robot_file}; check "
            "its gripper_open/gripper_closed and workspace there, and load it with "
            f"`motif-rl --plugin {s.robot_file} ...` (or MOTIF_PLUGINS={s.robot_file})"
        )
    for note in s.notes:
        print(f"[data] {note}")
    tasks = ", ".join(f"{t}: full" for t in s.pairs)
    print(
        f"[data] train: motif-rl{f' --plugin {s.robot_file}' if s.data_only else ''} train "
        f"tokenizer --recipe cpu data.source=demos data.dataset_dir={s.out} "
        f"'data.allocation={{{s.robot}: {{{tasks}}}}}'"
    )
    return 0


def register(subparsers) -> None:
    """Add the ``data`` command group."""
    data = subparsers.add_parser(
        "data", help="datasets in other formats (LeRobot v3.0)"
    ).add_subparsers(dest="data_command", required=True)

    p = data.add_parser(
        "export-lerobot", help="write a motif-rl dataset as LeRobot v3.0 datasets, one per robot"
    )
    p.add_argument("dataset", help="motif-rl dataset folder (<robot>/<Task>.h5 files)")
    p.add_argument("--out", required=True, help="output folder: OUT/<robot>/ per robot")
    p.add_argument("--robots", default=None, help="comma-separated robots (default: all)")
    p.add_argument("--fps", type=int, default=20, help="frames per second (ManiSkill: 20)")
    p.set_defaults(func=cmd_export)

    p = data.add_parser(
        "import-lerobot", help="read a local LeRobot v3.0 dataset into motif-rl's format"
    )
    p.add_argument("src", help="LeRobot dataset root (the folder with meta/info.json)")
    p.add_argument(
        "--robot",
        required=True,
        help="robot name: a registered robot, or a new name (becomes a data-only robot)",
    )
    p.add_argument("--out", required=True, help="output motif-rl dataset folder (replaced)")
    p.add_argument("--task", default=None, help="motif-rl task name for every episode")
    p.add_argument("--state-key", default="observation.state", help="joint state feature")
    p.add_argument("--action-key", default="action", help="action feature")
    p.add_argument(
        "--tcp-key", default="observation.tcp_pose", help="TCP pose feature [x,y,z,qw,qx,qy,qz]"
    )
    p.add_argument(
        "--env-state-key",
        default="observation.environment_state",
        help="object poses feature (E*7), or 'none'",
    )
    p.add_argument("--urdf", default=None, help="URDF for the TCP pose by forward kinematics")
    p.add_argument("--tcp-link", default=None, help="the TCP link of --urdf")
    p.add_argument("--joints", type=int, default=None, help="joints in qpos (new robot)")
    p.add_argument(
        "--camera",
        action="append",
        default=[],
        metavar="KEY=CAM",
        help="map a video feature to base_camera / wrist_camera (repeatable)",
    )
    p.set_defaults(func=cmd_import)
