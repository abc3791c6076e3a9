"""What a client sends to ``motif-rl serve``: one observation of one robot, checked key by key.

The wire keys are the env's TensorDict keys (docs/keys.md), one observation, no batch dim::

    robot             str                    the robot the server was started for (required)
    proprio           (2J,) float            [qpos, qvel] in the robot's own joint order
    tcp_pose          (7,) float             TCP [x, y, z, qw, qx, qy, qz], robot base frame, m
    task_state        (E, 7) float           object/goal poses, base frame (E = 3, zero rows unused)
    task_state_mask   (E,) bool              real rows of task_state
    rgb_base, rgb_wrist (H, W, 3) uint8      camera images (vision policies)
    instruction       str                    the task's instruction text, or
    instruction_id    () int                 its index (motif_rl.encoders.language)

Only the keys the policy reads are required (``info()`` lists them); ``robot_id`` is filled in
by the server. Floats may come as any float/int dtype (cast to float32), masks as bool or 0/1.
Unknown keys, wrong shapes or dtypes, NaN/inf and another robot's observation are refused with
an :class:`ObservationError` that names the key and the fix.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass

import numpy as np

from motif_rl import keys

ROBOT = "robot"  # wire-only: the robot's registry name
INSTRUCTION = "instruction"  # wire-only: instruction text (alternative to instruction_id)
IMAGE_KEYS = (keys.RGB_BASE, keys.RGB_WRIST)


class ObservationError(ValueError):
    """An observation the served policy cannot act on (the message names the key and the fix)."""


@dataclass(frozen=True)
class Field:
    """One observation entry: wire dtype and shape (None: any size)."""

    key: str
    dtype: str  # "float32", "bool", "int64" or "uint8"
    shape: tuple[int | None, ...]
    help: str

    def describe(self) -> str:
        dims = ", ".join("*" if n is None else str(n) for n in self.shape)
        return f"{self.key} ({dims}{',' if len(self.shape) == 1 else ''}) {self.dtype}"

    def to_dict(self) -> dict:
        return {"dtype": self.dtype, "shape": list(self.shape), "help": self.help}


def observation_fields(robot: str, in_keys: list[str]) -> dict[str, Field]:
    """The wire fields a module with ``in_keys`` needs for ``robot`` (``robot_id`` excluded);
    ValueError for a key a deployed robot cannot send."""
    from motif_rl.embodiment import get_embodiment
    from motif_rl.envs.spec import MAX_TASK_ENTITIES

    spec = get_embodiment(robot)
    E = MAX_TASK_ENTITIES
    known = {
        keys.PROPRIO: Field(
            keys.PROPRIO,
            "float32",
            (spec.proprio_dim,),
            f"[qpos ({spec.num_joints}), qvel ({spec.num_joints})] of {robot}",
        ),
        keys.TCP_POSE: Field(
            keys.TCP_POSE, "float32", (7,), "TCP [x, y, z, qw, qx, qy, qz], robot base frame (m)"
        ),
        keys.TASK_STATE: Field(
            keys.TASK_STATE,
            "float32",
            (E, 7),
            "object/goal poses [x, y, z, qw, qx, qy, qz], base frame; zero rows past the task's",
        ),
        keys.TASK_STATE_MASK: Field(keys.TASK_STATE_MASK, "bool", (E,), "real rows of task_state"),
        keys.RGB_BASE: Field(keys.RGB_BASE, "uint8", (None, None, 3), "third-person camera"),
        keys.RGB_WRIST: Field(keys.RGB_WRIST, "uint8", (None, None, 3), "wrist camera"),
        keys.INSTRUCTION_ID: Field(
            keys.INSTRUCTION_ID,
            "int64",
            (),
            "instruction index (or send 'instruction': its text)",
        ),
        keys.TASK_ID: Field(keys.TASK_ID, "int64", (), "task index (motif_rl.envs.list_tasks)"),
    }
    fields = {}
    for k in in_keys:
        if k == keys.ROBOT_ID:
            continue
        if k not in known:
            raise ValueError(
                f"this policy reads {k!r}, which a robot outside the simulator does not have "
                f"(servable inputs: {', '.join(known)}): serve a policy checkpoint (stage "
                "'policy' or 'diffusion_policy')"
            )
        fields[k] = known[k]
    return fields


def instruction_ids() -> dict[str, int]:
    """Instruction text -> INSTRUCTION_ID (the fixed set every language encoder caches)."""
    from motif_rl.encoders.language import instruction_texts

    return {text: i for i, text in instruction_texts().items()}


def _as_array(key: str, value) -> np.ndarray:
    if isinstance(value, np.ndarray):
        return value
    if isinstance(value, (bool, int, float, list)):
        try:
            return np.asarray(value)
        except ValueError as err:
            raise ObservationError(f"{key!r}: not a rectangular array ({err})") from None
    raise ObservationError(
        f"{key!r} is a {type(value).__name__}; send a numpy array (motif_rl.serve.codec encodes "
        "them)"
    )


def check_field(field: Field, value, robot: str) -> np.ndarray:
    """``value`` as a numpy array of ``field``'s dtype and shape, or ObservationError."""
    arr = _as_array(field.key, value)
    shape_ok = arr.ndim == len(field.shape) and all(
        want is None or want == got for want, got in zip(field.shape, arr.shape)
    )
    if not shape_ok:
        hint = f" = {field.help}" if field.key == keys.PROPRIO else ""
        raise ObservationError(
            f"{field.key!r} has shape {tuple(arr.shape)} but {robot}'s policy needs "
            f"{field.describe()}{hint}; send one observation (no batch dim) of the robot the "
            "server was started for"
        )
    kind = arr.dtype.kind
    if field.dtype == "float32":
        if kind not in "fiu":
            raise ObservationError(f"{field.key!r} has dtype {arr.dtype}; send float32 numbers")
        arr = arr.astype(np.float32)
        bad = int((~np.isfinite(arr)).sum())
        if bad:
            raise ObservationError(
                f"{field.key!r} holds {bad} NaN/inf value(s); send finite numbers (check the "
                "robot's state readout)"
            )
        return arr
    if field.dtype == "bool":
        if kind == "b":
            return arr
        if kind in "iu" and np.isin(arr, (0, 1)).all():
            return arr.astype(bool)
        raise ObservationError(
            f"{field.key!r} must be bool (or 0/1 integers), got {arr.dtype} {arr.tolist()}"
        )
    if field.dtype == "uint8":
        if arr.dtype != np.uint8:
            raise ObservationError(
                f"{field.key!r} has dtype {arr.dtype}; send the camera image as uint8 (0-255), "
                "H x W x 3 RGB"
            )
        return arr
    if kind not in "iu":  # int64 ids
        raise ObservationError(f"{field.key!r} has dtype {arr.dtype}; send an integer")
    return arr.astype(np.int64)


def check_observation(
    obs, robot: str, fields: dict[str, Field], instructions: dict[str, int] | None = None
) -> dict[str, np.ndarray]:
    """The checked arrays of one wire observation (keys of ``fields``), or ObservationError.

    instructions: text -> id for the ``instruction`` entry (default: :func:`instruction_ids`).
    """
    if not isinstance(obs, dict):
        raise ObservationError(
            f"the observation must be a map of key -> array, got {type(obs).__name__}"
        )
    sent = obs.get(ROBOT)
    if sent is None:
        raise ObservationError(
            f"the observation has no {ROBOT!r} entry; add 'robot': {robot!r} (the server checks "
            "that observations come from the robot it serves)"
        )
    if sent != robot:
        raise ObservationError(
            f"this server serves {robot!r} but the observation is from {sent!r}: start a server "
            f"for it (motif-rl serve --policy DIR --robot {sent}) or send {robot}'s observation"
        )
    wire_only = {ROBOT, INSTRUCTION}
    allowed = set(fields) | wire_only | {keys.INSTRUCTION_ID}
    contract = {v for k, v in vars(keys).items() if k.isupper() and isinstance(v, str)}
    unknown = sorted(k for k in obs if k not in allowed and k not in contract)
    if unknown:
        hints = []
        for k in unknown:
            close = difflib.get_close_matches(str(k), sorted(allowed), n=1)
            hints.append(f"{k!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
        raise ObservationError(
            f"unknown observation key(s) {', '.join(hints)}; this policy reads "
            f"{', '.join(f.describe() for f in fields.values())} plus 'robot'"
        )
    out = {}
    for key, field in fields.items():
        value = obs.get(key)
        if value is None and key == keys.INSTRUCTION_ID and INSTRUCTION in obs:
            value = _instruction_id(obs[INSTRUCTION], instructions)
        if value is None:
            extra = " or 'instruction' (its text)" if key == keys.INSTRUCTION_ID else ""
            raise ObservationError(
                f"the observation lacks {key!r}{extra}; this policy reads "
                f"{', '.join(f.describe() for f in fields.values())} plus 'robot'"
            )
        out[key] = check_field(field, value, robot)
    return out


def _instruction_id(text, instructions: dict[str, int] | None) -> int:
    table = instruction_ids() if instructions is None else instructions
    if not isinstance(text, str) or text not in table:
        known = "; ".join(f"{i}: {t!r}" for t, i in sorted(table.items(), key=lambda x: x[1]))
        raise ObservationError(
            f"unknown instruction {text!r}: the policy's language encoder knows only the fixed "
            f"set ({known}); send one of these texts or its instruction_id"
        )
    return table[text]


def example_observation(robot: str, fields: dict[str, Field], image_size: int = 128) -> dict:
    """A well-formed observation of zeros (masks all True, images ``image_size`` square): for
    a server check without a simulator and for benchmarks."""
    obs: dict = {ROBOT: robot}
    for key, f in fields.items():
        shape = tuple(image_size if n is None else n for n in f.shape)
        obs[key] = np.ones(shape, bool) if f.dtype == "bool" else np.zeros(shape, f.dtype)
    if keys.TCP_POSE in obs:
        obs[keys.TCP_POSE][3] = 1.0  # identity rotation
    return obs
