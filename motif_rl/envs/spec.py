"""Declarative environment specs: ``envs/robots/<robot>.yaml`` and ``envs/tasks/<Task>.yaml``.

A *robot env spec* holds what a robot needs in every task (its tabletop layout and
cameras); a *task spec* holds the task (upstream env id, instruction, episode length,
the scene actors that form the task state) and per-robot overrides. Merging the two
gives the :class:`PairSpec` one (robot, task) environment is built from.

Layout: upstream ManiSkill tasks place objects around the world origin, sized for the
Panda. A layout maps an upstream position (x, y) to ``center + scale * (x, y)`` so a
smaller robot gets the same task, shrunk into its reach. Cameras follow the same map
(their z is scaled too) unless a spec gives them explicitly.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import yaml

from motif_rl.config.overrides import deep_merge
from motif_rl.embodiment import get_embodiment, list_embodiments

MAX_TASK_ENTITIES = 3  # task_state holds up to this many (pose) entities; unused rows are masked


SPECS_ENV = "MOTIF_ENV_SPECS"


def env_spec_dir() -> Path:
    """The library's own spec folder (the repo's ``envs/``)."""
    return Path(__file__).resolve().parents[2] / "envs"


def env_spec_dirs() -> tuple[Path, ...]:
    """Spec folders in search order, lowest precedence first.

    1. the library's ``envs/``;
    2. each registered robot's ``EmbodimentSpec.env_dir`` (a plugin's own specs), in registry
       order;
    3. the folders of ``$MOTIF_ENV_SPECS`` (``os.pathsep``-separated), in order.

    A robot's ``robots/<name>.yaml`` is taken from the last folder that has one; a task's
    ``tasks/<Task>.yaml`` files are deep-merged in this order, so a later folder may add or
    change single keys (e.g. ``robots: {<name>: {layout: ...}}``) without copying the task.
    """
    dirs = [env_spec_dir()]
    for name in list_embodiments():
        own = get_embodiment(name).env_dir
        if own:
            dirs.append(Path(own).expanduser().resolve())
    dirs += [
        Path(p).expanduser().resolve() for p in os.environ.get(SPECS_ENV, "").split(os.pathsep) if p
    ]
    return tuple(dict.fromkeys(dirs))


def _dirs(spec_dir: Path | str | None) -> tuple[Path, ...]:
    return (Path(spec_dir),) if spec_dir is not None else env_spec_dirs()


@dataclass(frozen=True)
class Layout:
    """Affine map from upstream tabletop positions to this robot's workspace."""

    # World (x, y) that upstream's origin is moved to (metres).
    center: tuple[float, float] = (0.0, 0.0)
    # Factor applied to upstream xy offsets from the origin (and to camera heights).
    scale: float = 1.0

    def __post_init__(self) -> None:
        if len(self.center) != 2:
            raise ValueError(f"layout.center must have 2 values, got {self.center}")
        if not 0 < self.scale <= 2:
            raise ValueError(f"layout.scale must be in (0, 2], got {self.scale}")

    @property
    def is_identity(self) -> bool:
        return self.scale == 1.0 and tuple(self.center) == (0.0, 0.0)


@dataclass(frozen=True)
class CameraSpec:
    """A camera placed by eye/target (world frame), or mounted on the TCP (``mount: tcp``)."""

    # Camera position (world frame, or TCP frame when mounted).
    eye: tuple[float, float, float]
    # Point the camera looks at (same frame as ``eye``).
    target: tuple[float, float, float]
    # Image width and height in pixels.
    width: int = 128
    height: int = 128
    # Vertical field of view (radians).
    fov: float = 1.5708
    # "world" or "tcp" (moves with the end effector: the wrist camera).
    mount: str = "world"

    def __post_init__(self) -> None:
        if self.mount not in ("world", "tcp"):
            raise ValueError(f"camera mount must be 'world' or 'tcp', got {self.mount!r}")
        if self.width <= 0 or self.height <= 0:
            raise ValueError("camera width/height must be positive")


@dataclass(frozen=True)
class PairSpec:
    """Everything needed to build the environment of one (robot, task) pair."""

    # Registered robot name (see motif_rl.embodiment).
    robot: str
    # Task name, e.g. "PushCube".
    task: str
    # Upstream ManiSkill env id the variant subclasses, e.g. "PushCube-v1".
    upstream_env_id: str
    # Natural-language instruction of the task.
    instruction: str
    # Episode length (steps) before truncation.
    max_episode_steps: int
    # Attribute names of the scene actors whose poses form the task state (<= MAX_TASK_ENTITIES).
    entities: tuple[str, ...]
    # Where this robot's copy of the task is laid out.
    layout: Layout
    # Task attributes set before the scene is built (e.g. a smaller goal radius).
    attrs: dict[str, Any] = field(default_factory=dict)
    # Explicit cameras by uid ("base_camera", "render_camera", "wrist_camera", ...).
    cameras: dict[str, CameraSpec] = field(default_factory=dict)
    # Options of the pair's expert (:data:`EXPERT_KEYS`); absent keys: the expert's default.
    expert: dict[str, Any] = field(default_factory=dict)

    @property
    def gym_id(self) -> str:
        return f"Motif-{self.task}-{self.robot}-v1"


def _read_yaml(path: Path) -> dict:
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ValueError(f"{path}: invalid YAML ({err})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping at the top level")
    return data


@cache
def _task_files(dirs: tuple[Path, ...]) -> dict[str, tuple[Path, ...]]:
    """Task name -> its ``tasks/<Task>.yaml`` files, lowest precedence first."""
    out: dict[str, tuple[Path, ...]] = {}
    for d in dirs:
        for p in sorted((d / "tasks").glob("*.yaml")):
            out[p.stem] = (*out.get(p.stem, ()), p)
    return out


def list_tasks(spec_dir: Path | None = None) -> list[str]:
    """Task names with a spec under ``tasks/`` of the spec folders, in the paper's column order."""
    return _ordered(_task_files(_dirs(spec_dir)))


TASK_ORDER = ("PushCube", "PlaceSphere", "PullCube", "LiftPegUpright", "PickCube", "StackCube")


def _ordered(names) -> list[str]:
    names = list(names)
    return [t for t in TASK_ORDER if t in names] + [t for t in names if t not in TASK_ORDER]


_KNOWN_TASK_KEYS = {
    "task",
    "env_id",
    "instruction",
    "max_episode_steps",
    "entities",
    "robots",
    "attrs",
    "cameras",
    "layout",
}
_KNOWN_ROBOT_KEYS = {"robot", "layout", "cameras", "attrs", "max_episode_steps", "expert"}
# ``expert:`` options (robot spec, or a task's per-robot override) and what each must be.
EXPERT_KEYS = {
    # TCP height (m above the table) of the pushing experts (PushCube, PullCube); absent or
    # null: derived from the fingers' geometry (motif_rl.experts.pushing.push_height).
    "push_height": "a height in metres, 0 < h < 0.5, or null (derived from the fingers)",
}


def _check_expert(options: Any, where: Path) -> dict:
    """The ``expert:`` mapping of a spec file, validated (ValueError naming the file)."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"{where}: 'expert' must be a mapping of {sorted(EXPERT_KEYS)}")
    unknown = set(options) - set(EXPERT_KEYS)
    if unknown:
        raise ValueError(
            f"{where}: expert has unknown keys {sorted(unknown)}; allowed: {sorted(EXPERT_KEYS)}"
        )
    height = options.get("push_height")
    if height is not None and (
        isinstance(height, bool) or not isinstance(height, (int, float)) or not 0 < height < 0.5
    ):
        raise ValueError(
            f"{where}: expert.push_height={height!r} must be {EXPERT_KEYS['push_height']}"
        )
    return dict(options)


def load_pair_spec(robot: str, task: str, spec_dir: Path | None = None) -> PairSpec:
    """Merge ``robots/<robot>.yaml`` and ``tasks/<task>.yaml`` of the spec folders for one pair
    (:func:`env_spec_dirs`; ``spec_dir``: that one folder only)."""
    get_embodiment(robot)  # unknown robots fail here, listing the valid names (and plugins)
    return _load_pair_spec(robot, task, _dirs(spec_dir))


@cache
def _load_pair_spec(robot: str, task: str, dirs: tuple[Path, ...]) -> PairSpec:
    files = _task_files(dirs)
    if task not in files:
        raise KeyError(f"unknown task {task!r}; available tasks: {', '.join(_ordered(files))}")
    task_data: dict = {}
    for path in files[task]:
        layer = _read_yaml(path)
        unknown = set(layer) - _KNOWN_TASK_KEYS
        if unknown:
            raise ValueError(
                f"{path}: unknown keys {sorted(unknown)}; allowed: {sorted(_KNOWN_TASK_KEYS)}"
            )
        task_data = deep_merge(task_data, layer)
    task_path = files[task][-1]
    robot_paths = [d / "robots" / f"{robot}.yaml" for d in dirs]
    found = [p for p in robot_paths if p.exists()]
    if not found:
        raise FileNotFoundError(
            f"robot {robot!r} is registered but has no env spec robots/{robot}.yaml in any spec "
            f"folder ({', '.join(str(p) for p in robot_paths)}); add one, e.g. next to the "
            "plugin with EmbodimentSpec(env_dir=...) (see docs/embodiments.md)"
        )
    robot_path = found[-1]
    robot_data = _read_yaml(robot_path)
    unknown = set(robot_data) - _KNOWN_ROBOT_KEYS
    if unknown:
        raise ValueError(
            f"{robot_path}: unknown keys {sorted(unknown)}; allowed: {sorted(_KNOWN_ROBOT_KEYS)}"
        )
    per_robot = (task_data.get("robots") or {}).get(robot, {}) or {}
    unknown = set(per_robot) - _KNOWN_ROBOT_KEYS
    if unknown:
        raise ValueError(f"{task_path}: robots.{robot} has unknown keys {sorted(unknown)}")
    # Precedence: task-wide < robot defaults < task's per-robot override.
    expert = {
        **_check_expert(robot_data.get("expert"), robot_path),
        **_check_expert(per_robot.get("expert"), task_path),
    }
    merged = deep_merge(
        {k: task_data.get(k) or {} for k in ("attrs", "cameras")},
        {k: robot_data.get(k) or {} for k in ("attrs", "cameras")},
    )
    merged = deep_merge(merged, {k: per_robot.get(k) or {} for k in ("attrs", "cameras")})
    layout = per_robot.get("layout", robot_data.get("layout", task_data.get("layout"))) or {}
    entities = tuple(task_data.get("entities") or ())
    if not 1 <= len(entities) <= MAX_TASK_ENTITIES:
        raise ValueError(f"{task_path}: 'entities' must list 1..{MAX_TASK_ENTITIES} actor names")
    steps = int(per_robot.get("max_episode_steps", task_data.get("max_episode_steps", 0)))
    if steps <= 0:
        raise ValueError(f"{task_path}: max_episode_steps must be a positive integer")
    for key in ("env_id", "instruction"):
        if not task_data.get(key):
            raise ValueError(f"{task_path}: missing required key {key!r}")
    return PairSpec(
        robot=robot,
        task=task,
        upstream_env_id=task_data["env_id"],
        instruction=str(task_data["instruction"]),
        max_episode_steps=steps,
        entities=entities,
        layout=Layout(
            center=tuple(layout.get("center", (0.0, 0.0))), scale=float(layout.get("scale", 1.0))
        ),
        attrs=dict(merged["attrs"]),
        cameras={
            uid: CameraSpec(**{k: tuple(v) if isinstance(v, list) else v for k, v in cam.items()})
            for uid, cam in merged["cameras"].items()
        },
        expert={k: v for k, v in expert.items() if v is not None},
    )


def all_pairs(
    robots: list[str] | None = None, tasks: list[str] | None = None
) -> list[tuple[str, str]]:
    """(robot, task) pairs in table order: robots outer, tasks inner."""
    return [(r, t) for r in (robots or list_embodiments()) for t in (tasks or list_tasks())]


def instruction_index(task: str) -> int:
    """Stable integer id of a task's instruction (one instruction per task)."""
    tasks = list_tasks()
    if task not in tasks:
        raise KeyError(f"unknown task {task!r}; available tasks: {', '.join(tasks)}")
    return tasks.index(task)
