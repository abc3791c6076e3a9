"""The ``data:`` section: where windows come from (dataset, allocation table + K) and how they
are cut."""

from __future__ import annotations

from dataclasses import dataclass, field

from motif_rl.config.validate import check as _check

ALLOCATION_VALUES = ("full", "few", "none")


def _interleaved_allocation() -> dict[str, dict[str, str]]:
    """Paper Table 2a: each robot has two few-shot ("few") tasks, the rest are "full"."""
    tasks = ["PushCube", "PlaceSphere", "PullCube", "LiftPegUpright", "PickCube", "StackCube"]
    few = {
        "panda": {"PushCube", "PlaceSphere"},
        "xarm6": {"PullCube", "LiftPegUpright"},
        "widowxai": {"PickCube", "StackCube"},
    }
    return {
        robot: {t: ("few" if t in fewset else "full") for t in tasks}
        for robot, fewset in few.items()
    }


@dataclass
class DataConfig:
    """Where windows come from and how they are cut."""

    # "synthetic" (generated motions, motif_rl.data.synthetic) or "demos" (trajectory files)
    source: str = "synthetic"
    # folder with the demonstration files (used when source="demos")
    dataset_dir: str = "data/demos"
    # robot -> task -> "full" | "few" | "none" (paper Table 2a)
    allocation: dict[str, dict[str, str]] = field(default_factory=_interleaved_allocation)
    # K: a "few" pair keeps its first K demonstrations (K in {1, 3, 5, 10, 50})
    shots: int = 5
    # a "full" pair keeps its first this-many demonstrations
    full_demos: int = 50
    # steps the generated demos record after the expert's first success, its last targets held
    # (`demos generate --hold-steps`; run.generate_demos); 0 = demos end at the success. A
    # dataset_dir made with another value is refused: give a new data.dataset_dir
    hold_steps: int = 0
    # H_s: steps in a Stage I pose window
    window_size: int = 32
    # H_a: steps in an action chunk (Stages II/III)
    action_horizon: int = 16
    # kinematic trajectory canonicalisation (first-pose frame + workspace scale) on/off
    ktc: bool = True
    # share of each pair's episodes held out for validation and analysis
    val_fraction: float = 0.1
    # background loader processes (0 = load in the training process)
    num_workers: int = 0
    # seed of the generated dataset (source="synthetic"; independent of the run seed)
    synthetic_seed: int = 0
    # shortest generated episode (actions)
    synthetic_min_steps: int = 40
    # longest generated episode (actions)
    synthetic_max_steps: int = 80
    # std of the noise added to generated TCP positions (m)
    synthetic_pose_noise: float = 0.002

    def __post_init__(self):
        _check(
            self.source in ("synthetic", "demos"),
            f"data.source must be 'synthetic' or 'demos', got {self.source!r}",
        )
        _check(self.shots >= 1, f"data.shots (K) must be >= 1, got {self.shots}")
        _check(self.full_demos >= 1, f"data.full_demos must be >= 1, got {self.full_demos}")
        _check(self.hold_steps >= 0, f"data.hold_steps must be >= 0, got {self.hold_steps}")
        _check(
            self.window_size >= 2, f"data.window_size (H_s) must be >= 2, got {self.window_size}"
        )
        _check(
            self.action_horizon >= 1,
            f"data.action_horizon (H_a) must be >= 1, got {self.action_horizon}",
        )
        _check(
            0.0 <= self.val_fraction < 1.0,
            f"data.val_fraction must be in [0, 1), got {self.val_fraction}",
        )
        _check(self.num_workers >= 0, f"data.num_workers must be >= 0, got {self.num_workers}")
        _check(
            1 <= self.synthetic_min_steps <= self.synthetic_max_steps,
            "need 1 <= data.synthetic_min_steps <= data.synthetic_max_steps, got "
            f"{self.synthetic_min_steps}, {self.synthetic_max_steps}",
        )
        _check(
            self.synthetic_pose_noise >= 0,
            f"data.synthetic_pose_noise must be >= 0, got {self.synthetic_pose_noise}",
        )
        _check(
            bool(self.allocation),
            "data.allocation is empty: give robot -> task -> 'full'|'few'|'none'",
        )
        for robot, row in self.allocation.items():
            _check(
                isinstance(row, dict) and bool(row),
                f"data.allocation.{robot} must map task names to 'full'|'few'|'none'",
            )
            for task, kind in row.items():
                _check(
                    kind in ALLOCATION_VALUES,
                    f"data.allocation.{robot}.{task} must be 'full', 'few' or 'none', got {kind!r}",
                )
