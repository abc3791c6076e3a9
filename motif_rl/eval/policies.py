"""What ``motif-rl eval --policy`` accepts: ``random``, ``hold`` or a checkpoint directory.

``random`` samples uniform joint targets (the floor every method must beat); ``hold``
commands the current arm joint positions with the gripper open (a deterministic
do-nothing policy, used as a base policy in tests).

Which pairs are Few and which Full (:func:`eval_allocation`): a checkpoint's own training split
(its manifest); for ``random`` / ``hold`` the allocation given by ``--allocation`` (a table or a
YAML/JSON file) or ``--recipe`` (that recipe's ``data.allocation``), else the paper's Table 2a.

A checkpoint's ``manifest.json`` names its ``stage``; :data:`ACTOR_LOADERS` maps a stage
to the function that turns the checkpoint into a TorchRL actor for one robot:

    policy            the MOTIF policy              motif_rl.policy.actor.load_actor
    diffusion_policy  the Diffusion Policy baseline motif_rl.baselines.actor.load_dp_actor
                      (refused when its robot table is not this process's: its one-hot)
    gt_motif_oracle   the gt-motif upper bound      motif_rl.policy.oracle.load_oracle_actor
    residual          a policy refined by residual RL: its base policy (recorded in the
                      checkpoint) through :func:`load_policy`, plus the residual
                      (motif_rl.residual.actor.load_residual_actor)

Test-time settings (``motif-rl eval ... KEY=VALUE``) reach the loaders of the stages in
:data:`SETTINGS_MODULES`, each checked by its own module: ``policy.*`` keys
(``motif_rl.policy.rollout_settings``) for a MOTIF policy and its gt-motif oracle,
``baseline_dp.*`` keys (``motif_rl.baselines.rollout_settings``) for the Diffusion Policy
baseline. Another family's keys, and any settings for other policies, are refused
(:func:`resolve_test_time`, :func:`load_policy`; :func:`check_test_time` for an EvalRequest).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import torch
from tensordict.nn import TensorDictModuleBase

from motif_rl.baselines import rollout_settings as dp_settings
from motif_rl.baselines.actor import load_dp_actor
from motif_rl.config.overrides import ConfigError, parse_overrides
from motif_rl.policy import rollout_settings as motif_settings
from motif_rl.policy.actor import load_actor as load_motif_actor
from motif_rl.policy.oracle import ORACLE_STAGE, load_oracle_actor
from motif_rl.residual.actor import RESIDUAL_STAGE, load_residual_actor


def load_refined_actor(ckpt_dir: Path, robot: str) -> TensorDictModuleBase:
    """The residual RL policy of ``ckpt_dir``, its base policy loaded by :func:`load_policy`."""
    return load_residual_actor(ckpt_dir, robot, load_base=_load_base_policy)


def load_dp_actor_checked(ckpt_dir: Path, robot: str, **settings) -> TensorDictModuleBase:
    """``load_dp_actor`` for a checkpoint in which ``robot`` has the id it has in this process: the
    DP baseline feeds ``robot_id`` as a one-hot, whose columns cannot be re-ordered by name at load
    time (robots registered after it, in either process, do not matter). settings: its test-time
    keywords (``motif_rl.baselines.rollout_settings``)."""
    from motif_rl.checkpoint import CheckpointError, load_checkpoint
    from motif_rl.embodiment import robot_table

    ckpt = load_checkpoint(ckpt_dir)
    ckpt.robot_rows((robot,))  # unregistered robots: names the plugin to load
    theirs, mine = ckpt.robot_table, robot_table()
    if theirs.index(robot) != mine.index(robot):
        raise CheckpointError(
            f"the DP baseline {ckpt.path} was trained with {robot} as robot {theirs.index(robot)} "
            f"(robot table {theirs}), this process has it as robot {mine.index(robot)} ({mine}): "
            "its robot one-hot would mix robots; load the same robot plugins in the same order "
            "as at training"
        )
    return load_dp_actor(ckpt_dir, robot, **settings)


def _load_base_policy(
    spec: str, robot: str, test_time: Mapping[str, Any] | None = None
) -> TensorDictModuleBase:
    """A residual's base policy, with the test-time settings it was trained with (its manifest's
    ``base_test_time``); no env: a base policy needs no action spec."""
    return load_policy(spec, robot, None, test_time)


# manifest "stage" -> loader (ckpt_dir, robot) -> TorchRL actor
ACTOR_LOADERS: dict[str, Callable[[Path, str], TensorDictModuleBase]] = {
    "policy": load_motif_actor,
    "diffusion_policy": load_dp_actor_checked,
    RESIDUAL_STAGE: load_refined_actor,
    ORACLE_STAGE: load_oracle_actor,
}


# manifest "stage" -> the module of the test-time settings its loader takes (ROLLOUT_KEYS,
# SETTINGS, parse_rollout_settings, check_rollout_settings, rollout_kwargs, saved_config,
# with_rollout_settings)
SETTINGS_MODULES = {
    "policy": motif_settings,
    ORACLE_STAGE: motif_settings,
    "diffusion_policy": dp_settings,
}
# the checkpoints that take each family of keys, for error messages
_FAMILIES = {
    motif_settings: f"a MOTIF policy checkpoint (stage policy) or its gt-motif oracle "
    f"({ORACLE_STAGE})",
    dp_settings: "a Diffusion Policy baseline checkpoint (stage diffusion_policy)",
}


class PolicyError(ValueError):
    """The ``--policy`` argument names nothing that can act."""


BUILTIN_POLICIES = ("random", "hold")


def describe_policy(spec: str) -> dict:
    """JSON-able identity of a policy spec (goes into the evaluation's identity)."""
    if spec in BUILTIN_POLICIES:
        return {"policy": spec}
    path = Path(spec).expanduser().resolve()
    manifest = _manifest(path)
    return {"policy": str(path), "stage": manifest.get("stage"), "step": manifest.get("step")}


def policy_allocation(spec: str) -> dict | None:
    """The few/full allocation the policy was trained with (from its manifest), if any."""
    if spec in BUILTIN_POLICIES:
        return None
    from motif_rl.eval.protocol import allocation_from_manifest

    return allocation_from_manifest(_manifest(Path(spec).expanduser().resolve()))


def _allocation_table(value: str) -> dict:
    """``--allocation``: an inline ``{robot: {Task: few|full}}`` table, or a YAML/JSON file of
    one."""
    import yaml

    from motif_rl.config.overrides import parse_yaml_value

    table = parse_yaml_value(value, "--allocation")
    if isinstance(table, str) and Path(table).expanduser().is_file():
        path = Path(table).expanduser()
        try:
            table = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError) as err:
            raise PolicyError(f"--allocation {path}: cannot read it as YAML/JSON ({err})") from None
    if not isinstance(table, dict):
        raise PolicyError(
            f"--allocation {value!r}: expected a table like '{{panda: {{PushCube: few}}, xarm6: "
            "{PushCube: full}}' or a YAML/JSON file holding one"
        )
    return table


def eval_allocation(
    spec: str, allocation: str | None = None, recipe: str | None = None
) -> tuple[dict | None, str]:
    """``(allocation, source)`` that ``motif-rl eval --policy spec`` evaluates with.

    A checkpoint: the split it was trained with (``--allocation`` / ``--recipe`` may only
    repeat it). ``random`` / ``hold``: ``--allocation`` (a table or a file), or the
    ``data.allocation`` of ``--recipe``; neither: None (the paper's Table 2a). ``source`` names
    where the table came from, for error messages (``"<source>: panda/PushCube, ..."``). Every
    robot of a given table must be registered (its plugin loaded) and every task known.
    """
    from motif_rl.eval.protocol import validate_allocation

    if allocation is not None and recipe is not None:
        raise PolicyError("--allocation and --recipe both name an allocation: give one of them")
    given, source = None, "the paper's Table 2a has (other robots: --allocation or --recipe)"
    if allocation is not None:
        given, source = validate_allocation(_allocation_table(allocation)), "--allocation has"
    elif recipe is not None:
        from motif_rl.config import load_recipe

        given = validate_allocation(load_recipe(recipe).data.allocation)
        source = f"recipe {recipe}'s data.allocation has"
    if given is not None:
        from motif_rl.embodiment import get_embodiment
        from motif_rl.envs.spec import list_tasks

        for robot, row in given.items():
            get_embodiment(robot)  # KeyError naming the registered robots and the plugin fix
            unknown = [t for t in row if t not in list_tasks()]
            if unknown:
                raise KeyError(
                    f"{source.removesuffix(' has')}: unknown task(s) {', '.join(unknown)} for "
                    f"{robot}; available tasks: {', '.join(list_tasks())}"
                )
    trained = policy_allocation(spec)
    if trained is None:
        return given, source
    if given is not None and given != trained:
        raise PolicyError(
            f"--policy {spec} was trained with the split {trained}; {source.removesuffix(' has')} "
            f"differs ({given}): a checkpoint is evaluated on its own split, drop the option"
        )
    return trained, f"--policy {spec} was trained with the split of"


def policy_metadata(spec: str) -> dict:
    """What a report needs to label the policy's run: ``shots`` (K of its training split) when
    its manifest records it."""
    if spec in BUILTIN_POLICIES:
        return {}
    dataset = _manifest(Path(spec).expanduser().resolve()).get("dataset") or {}
    return (
        {"shots": int(dataset["shots"])}
        if isinstance(dataset, dict) and dataset.get("shots") is not None
        else {}
    )


def trained_observation(spec: str, _depth: int = 0) -> tuple[str, str] | None:
    """``("rgb" | "state", why)``: the observation a checkpoint's actor was trained to read, from
    its manifests alone (no model is loaded); None for ``random`` / ``hold``, or when they do not
    say (a missing predictor checkpoint: the actor loader reports that).

    A MOTIF policy (and its gt-motif oracle) reads images when its Stage II predictor has a
    vision encoder (``manifest["encoders"]["parts"]["vision"]``); the DP baseline reads state; a
    residual reads what its base policy reads (its own inputs are in both modes).
    """
    from motif_rl.checkpoint import CheckpointError

    if spec in BUILTIN_POLICIES or _depth > 4:
        return None
    manifest = _manifest(Path(spec).expanduser().resolve())
    stage = manifest.get("stage")
    if stage == RESIDUAL_STAGE:
        base = manifest.get("base_policy")
        if not isinstance(base, str) or not (base in BUILTIN_POLICIES or Path(base).is_dir()):
            return None
        found = trained_observation(base, _depth + 1)
        return None if found is None else (found[0], f"its base policy {base}: {found[1]}")
    if stage == "diffusion_policy":
        return "state", "the Diffusion Policy baseline reads state observations"
    from motif_rl.config.policy import context_parts

    model = (_config(Path(spec).expanduser().resolve()).get("policy") or {}).get("model") or {}
    context = str(model.get("context", "stage2"))
    if "images" in context_parts(context):
        return "rgb", f"its own image encoder reads cameras (policy.model.context={context})"
    predictor = (manifest.get("conditioning") or {}).get("predictor_checkpoint")
    if not isinstance(predictor, str) or not Path(predictor).is_dir():
        return None
    try:
        parts = (_manifest(Path(predictor)).get("encoders") or {}).get("parts") or {}
    except (PolicyError, CheckpointError):
        return None
    vision = parts.get("vision")
    if vision:
        cameras = ", ".join(vision.get("cameras") or []) or "its cameras"
        return "rgb", (
            f"its Stage II predictor {predictor} encodes {cameras} with "
            f"vision={vision.get('kind', '?')}"
        )
    return "state", f"its Stage II predictor {predictor} has no vision encoder"


def check_observation(spec: str, obs: str) -> None:
    """Refuse an ``--obs`` other than the one the policy was trained with, saying what to run."""
    trained = trained_observation(spec)
    if trained is None or trained[0] == obs:
        return
    want, why = trained
    if want == "rgb":
        raise PolicyError(
            f"--policy {spec} reads camera images ({why}), but --obs {obs} gives it none: "
            f"evaluate it with RGB observations, motif-rl eval --policy {spec} --obs rgb ..."
        )
    raise PolicyError(
        f"--policy {spec} was trained on state observations ({why}); --obs {obs} would render "
        "cameras it never reads (same results, several times slower): drop --obs rgb, or "
        "evaluate a policy whose predictor has predictor.encoders.vision=cnn|dinov2"
    )


def _family(key: str):
    """The settings module whose keys ``key`` belongs to (by its first part: ``policy.`` /
    ``baseline_dp.``), or None."""
    head = key.split(".", 1)[0]
    return next((m for m in _FAMILIES if m.SETTINGS.section == head), None)


def _all_keys_text() -> str:
    return "; ".join(f"{m.allowed_keys_text()} for {what}" for m, what in _FAMILIES.items())


def check_test_time(settings: Mapping[str, Any] | None) -> dict[str, Any]:
    """``EvalRequest.test_time`` typed and sorted by key, by the module of its keys' family;
    ConfigError for a key of no family, a bad type, or keys of two families (a checkpoint takes
    one). Which checkpoint takes them, and the ranges, are checked by :func:`resolve_test_time`
    and the loaders."""
    settings = dict(settings or {})
    if not settings:
        return {}
    families = {}
    for key in settings:
        module = _family(key)
        if module is None:
            raise ConfigError(
                f"{key} is not a test-time setting (unknown key); allowed keys: {_all_keys_text()}"
            )
        families.setdefault(module, []).append(key)
    if len(families) > 1:
        raise ConfigError(
            "test-time settings "
            + " and ".join(f"{', '.join(k)} (for {_FAMILIES[m]})" for m, k in families.items())
            + " cannot be mixed: a checkpoint takes one family"
        )
    return next(iter(families)).check_rollout_settings(settings)


def _settings_module(spec: str, stage: str | None, keys: Iterable[str]):
    """The settings module of ``--policy spec`` (its manifest ``stage``; None: a built-in) for
    the given keys: PolicyError for a policy whose loader takes none, ConfigError for a key of
    another checkpoint's family (naming this checkpoint's allowed keys)."""
    keys = list(keys)
    module = SETTINGS_MODULES.get(stage)
    if module is None:
        what = {
            None: "a built-in policy",
            RESIDUAL_STAGE: "a residual checkpoint (its base acts with the settings it was "
            "trained with, its manifest's base_test_time: motif-rl residual ... policy.*=...)",
        }.get(stage, f"a {stage!r} checkpoint")
        raise PolicyError(
            f"test-time settings ({', '.join(keys)}) apply to "
            + ", or to ".join(_FAMILIES.values())
            + f"; --policy {spec} is {what}: drop them"
        )
    for key in keys:
        other = _family(key)
        if other is not None and other is not module:
            raise ConfigError(
                f"{key} is a test-time setting of {_FAMILIES[other]}, not of --policy {spec} "
                f"(stage {stage}); allowed keys for it: {module.allowed_keys_text()}"
            )
    return module


def _check_against_checkpoint(
    module, ckpt: Path, manifest: dict, config: dict, settings: dict
) -> None:
    """The test-time ``settings`` against a checkpoint's ``config.json`` and action horizon (no
    weights), by its stage's settings ``module``: PolicyError when they cannot be read."""
    try:
        cfg = module.saved_config(config)
        horizon = int(manifest["shapes"]["action_horizon"])
    except (KeyError, TypeError) as err:
        raise PolicyError(
            f"{ckpt}: cannot read the {module.SETTINGS.section} config and action horizon the "
            f"test-time settings are checked against ({type(err).__name__}: {err})"
        ) from None
    module.with_rollout_settings(cfg, horizon, **module.rollout_kwargs(settings))


def resolve_test_time(spec: str, words: Iterable[str]) -> dict[str, Any]:
    """The test-time settings of ``motif-rl eval``'s ``key=value`` words for ``--policy spec``:
    ``{"policy.actor.n_action_steps": 4, ...}`` or ``{"baseline_dp.sampler": "ddpm", ...}``
    (typed, sorted), parsed by the module of the checkpoint's stage and checked against its own
    config and action horizon without loading its weights. ConfigError for a key that is not a
    test-time setting of this checkpoint or a bad value, PolicyError for a policy whose loader
    takes none; ``{}`` without words."""
    from motif_rl.checkpoint import CONFIG_FILE, resolve_checkpoint

    words = list(words)
    if not words:
        return {}
    keys = [key for key, _ in parse_overrides(words)]  # ConfigError: not key=value
    if spec in BUILTIN_POLICIES:
        _settings_module(spec, None, keys)
    path = Path(spec).expanduser().resolve()
    manifest = _manifest(path)
    module = _settings_module(spec, manifest.get("stage"), keys)
    settings = module.parse_rollout_settings(words)
    ckpt = resolve_checkpoint(path)
    try:
        config = json.loads((ckpt / CONFIG_FILE).read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise PolicyError(
            f"{ckpt}: cannot read the config the test-time settings are checked against "
            f"({type(err).__name__}: {err})"
        ) from None
    _check_against_checkpoint(module, ckpt, manifest, config, settings)
    return settings


def load_policy(
    spec: str, robot: str, env, test_time: Mapping[str, Any] | None = None
) -> TensorDictModuleBase:
    """A TorchRL actor for ``robot`` acting in ``env`` (used for its action spec).

    test_time: dotted test-time settings (:func:`resolve_test_time`), passed to the loader as
    keywords; refused (PolicyError) for a policy whose loader does not take them, ConfigError for
    another checkpoint's keys."""
    settings = dict(test_time or {})
    if spec in BUILTIN_POLICIES and settings:
        _settings_module(spec, None, settings)
    if spec == "random":
        from torchrl.envs.utils import RandomPolicy

        return RandomPolicy(env.action_spec)
    if spec == "hold":
        return hold_policy(robot)
    path = Path(spec).expanduser().resolve()
    stage = _manifest(path).get("stage")
    loader = ACTOR_LOADERS.get(stage)
    if loader is None:
        raise PolicyError(
            f"{path}: a checkpoint of stage {stage!r} cannot act; evaluate a policy checkpoint "
            f"(stages {', '.join(ACTOR_LOADERS)}) or 'random'"
        )
    if not settings:
        return loader(path, robot)
    module = _settings_module(spec, stage, settings)
    return loader(path, robot, **module.rollout_kwargs(settings))


class _HoldJoints(torch.nn.Module):
    def __init__(self, num_arm_joints: int, gripper_open: float):
        super().__init__()
        self.num_arm_joints, self.gripper_open = num_arm_joints, gripper_open

    def forward(self, proprio: torch.Tensor) -> torch.Tensor:
        arm = proprio[..., : self.num_arm_joints]
        return torch.cat([arm, torch.full_like(arm[..., :1], self.gripper_open)], dim=-1)


def hold_policy(robot: str):
    """TensorDictModule: proprio (B, 2J) -> action (B, A) = current arm joints + gripper open."""
    from tensordict.nn import TensorDictModule

    from motif_rl import keys
    from motif_rl.embodiment import get_embodiment

    spec = get_embodiment(robot)
    return TensorDictModule(
        _HoldJoints(spec.num_arm_joints, spec.gripper_open),
        in_keys=[keys.PROPRIO],
        out_keys=[keys.ACTION],
    )


def _config(path: Path) -> dict:
    """A checkpoint's config.json ({} when it has none or it does not parse: the loader says so)."""
    from motif_rl.checkpoint import CheckpointError, resolve_checkpoint

    try:
        return json.loads((resolve_checkpoint(path) / "config.json").read_text())
    except (OSError, ValueError, CheckpointError):
        return {}


def _manifest(path: Path) -> dict:
    if not path.is_dir():
        raise PolicyError(f"--policy {path}: not a checkpoint directory (nor 'random' / 'hold')")
    from motif_rl.checkpoint import resolve_checkpoint

    ckpt = resolve_checkpoint(path)
    try:
        return json.loads((ckpt / "manifest.json").read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise PolicyError(
            f"{ckpt}/manifest.json: cannot read the checkpoint manifest ({err})"
        ) from None
