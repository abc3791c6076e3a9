"""Data-only embodiments: robots that exist in a dataset but have no simulator.

A real arm recorded in a LeRobot dataset (ARX5, Piper, ...) trains Stages I-III like any robot,
but ManiSkill cannot build it. Its :class:`EmbodimentSpec` has ``robot_uid = ""`` (no ManiSkill
agent) and lives in a JSON file (``<dataset>/embodiments/<name>.json``, written by
``motif-rl data import-lerobot``)::

    {"motif_data_only_robot": 1,
     "spec": {"name": "arx5", "action_dim": 7, "num_joints": 7, ...},   # EmbodimentSpec fields
     "tcp": {"source": "column", "key": "observation.tcp_pose"}}        # or "urdf" + "link"

Register it like any plugin: ``motif-rl --plugin DIR/embodiments/arx5.json ...`` or
``MOTIF_PLUGINS=DIR/embodiments/arx5.json`` (``plugins`` hands ``.json`` names to
:func:`register_data_only_file`). ``env_dir`` in the file is relative to the file. Anything that
needs the simulator (evaluation, demo generation) calls :func:`require_simulator` and stops
with a message that says so.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from motif_rl.embodiment.spec import EmbodimentSpec

FILE_VERSION = 1
FILE_KEY = "motif_data_only_robot"
TCP_SOURCES = ("column", "urdf")


class NoSimulatorError(RuntimeError):
    """A simulator was asked for a robot that only exists in a dataset."""


def is_data_only(spec: EmbodimentSpec) -> bool:
    """True for a robot without a ManiSkill agent (``robot_uid == ""``)."""
    return not spec.robot_uid


def require_simulator(spec: EmbodimentSpec) -> None:
    """:class:`NoSimulatorError` naming the robot when ``spec`` is data-only."""
    if is_data_only(spec):
        raise NoSimulatorError(
            f"robot {spec.name!r} is a data-only embodiment (imported from a dataset, no "
            "ManiSkill agent): motif-rl can train on its demonstrations but has no simulator to "
            "evaluate or generate demos in; run its policy on the real robot, or evaluate the "
            "simulated robots of the same checkpoint"
        )


def data_only_embodiment(
    name: str,
    *,
    action_dim: int,
    num_joints: int,
    workspace_low: tuple[float, float, float],
    workspace_high: tuple[float, float, float],
    gripper_open: float = 1.0,
    gripper_closed: float = -1.0,
    tcp_link: str = "",
    approach_axis: str = "z",
    display_name: str = "",
    env_dir: str = "",
) -> EmbodimentSpec:
    """An :class:`EmbodimentSpec` without a simulator: ``action_dim - 1`` arm joints + 1
    gripper command, ``num_joints`` in qpos, the workspace box (base frame, m) that sets KTC's
    scale."""
    return EmbodimentSpec(
        name=name,
        display_name=display_name or name,
        robot_uid="",
        asset_id=None,
        asset_subdir="",
        control_mode="pd_joint_pos",
        action_dim=action_dim,
        num_joints=num_joints,
        num_arm_joints=action_dim - 1,
        tcp_link=tcp_link,
        approach_axis=approach_axis,
        gripper_open=float(gripper_open),
        gripper_closed=float(gripper_closed),
        base_position=(0.0, 0.0, 0.0),
        rest_qpos=(0.0,) * num_joints,
        rest_qpos_noise=0.0,
        workspace_low=tuple(float(v) for v in workspace_low),
        workspace_high=tuple(float(v) for v in workspace_high),
        env_dir=env_dir,
    )


def spec_to_file_dict(spec: EmbodimentSpec, tcp: dict, env_dir: str = "") -> dict:
    """The JSON object of a data-only robot file (``env_dir`` relative to the file)."""
    if tcp.get("source") not in TCP_SOURCES:
        raise ValueError(f"tcp.source must be one of {TCP_SOURCES}, got {tcp.get('source')!r}")
    fields = dataclasses.asdict(spec)
    fields["env_dir"] = env_dir
    return {FILE_KEY: FILE_VERSION, "spec": fields, "tcp": dict(tcp)}


def read_data_only_file(path: str | Path) -> tuple[EmbodimentSpec, dict]:
    """``(spec, tcp)`` of a data-only robot file; ``env_dir`` is resolved against the file."""
    path = Path(path).expanduser().resolve()
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"data-only robot file {path} does not exist") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"data-only robot file {path}: not valid JSON ({err})") from None
    if not isinstance(data, dict) or data.get(FILE_KEY) != FILE_VERSION:
        raise ValueError(
            f"{path}: not a data-only robot file (expected {{{FILE_KEY!r}: {FILE_VERSION}, "
            "'spec': {...}}}, as `motif-rl data import-lerobot` writes)"
        )
    fields = dict(data.get("spec") or {})
    known = {f.name for f in dataclasses.fields(EmbodimentSpec)}
    unknown = sorted(set(fields) - known)
    if unknown:
        raise ValueError(f"{path}: unknown spec fields {unknown}; allowed: {sorted(known)}")
    if fields.get("robot_uid"):
        raise ValueError(f"{path}: a data-only robot has robot_uid '', got {fields['robot_uid']!r}")
    for key in ("base_position", "rest_qpos", "workspace_low", "workspace_high", "wrist_cameras"):
        if key in fields:
            fields[key] = tuple(fields[key])
    if "base_orientation" in fields:
        fields["base_orientation"] = tuple(fields["base_orientation"])
    if fields.get("env_dir"):
        fields["env_dir"] = str((path.parent / fields["env_dir"]).resolve())
    try:
        spec = EmbodimentSpec(**fields)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{path}: {err}") from None
    return spec, dict(data.get("tcp") or {"source": "column"})


def register_data_only_file(path: str | Path) -> EmbodimentSpec:
    """Register the robot of a data-only robot file (again: a no-op if the same spec is there)."""
    from motif_rl.embodiment.registry import _REGISTRY, register_embodiment

    spec, _ = read_data_only_file(path)
    have = _REGISTRY.get(spec.name)
    if have is not None:
        if have == spec:
            return have
        raise ValueError(
            f"{path}: robot {spec.name!r} is already registered with a different spec; rename "
            "one of them (the 'name' in the file)"
        )
    return register_embodiment(spec)
