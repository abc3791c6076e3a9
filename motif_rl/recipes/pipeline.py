"""``motif-rl run``: one recipe end to end, resumable step by step, sharing stages between recipes.

    run.method=motif (policy.motif = predicted | none | ground_truth)
      demos      -> data.dataset_dir              generated when missing (the generator resumes)
      render     -> _stages/render/<hash>         only when Stage II needs RGB the demos lack
      tokenizer  -> _stages/tokenizer/<hash>              Stage I
      predictor  -> _stages/predictor/<hash>              Stage II (frozen Stage I)
      policy     -> _stages/policy/<hash>                 Stage III (frozen Stage II)
      eval       -> <run>/eval                    ground_truth: with the expert-reference oracle
    run.method=diffusion-policy
      demos -> baseline_dp -> _stages/baseline_dp/<hash> -> eval

The run directory is ``<runs>/<recipe name>/<hash of the full config>``: the same recipe and
overrides always land in the same folder, so rerunning an interrupted run continues it. The
training stages live in ``<runs>/_stages`` under the hash of the config they train with
(``motif_rl.recipes.stages``): a stage another recipe already trained with the same inputs
is reused, an interrupted one resumes from its last checkpoint. ``<run>/run.json`` records the
config, the command, and each step's output, stage folder, hash, whether it was reused, and
its duration; ``<run>/<stage>`` links to the stage folder.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import shlex
import sys
import time
from pathlib import Path

from motif_rl.config import RecipeConfig
from motif_rl.config.overrides import to_dict
from motif_rl.io import atomic_write_text, folder_lock
from motif_rl.recipes.stages import (
    STAGES_DIRNAME,
    StageResult,
    link_stage,
    recipe_stage,
    run_stage,
)


def run_dir_for(cfg: RecipeConfig, root: str | Path = "runs", dp=None) -> Path:
    """``<root>/<name>/<sha256(config)[:10]>`` (the DP baseline's section joins the hash when
    given; settings at their neutral value do not, ``motif_rl.config.neutral``)."""
    from motif_rl.config.neutral import without_neutral

    config = to_dict(cfg) if dp is None else {**to_dict(cfg), "baseline_dp": to_dict(dp)}
    config = without_neutral(config)
    digest = hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:10]
    return Path(root) / cfg.name / digest


def method_label(cfg: RecipeConfig) -> str:
    """The method name results.json and reports show: ``run.label``, else the recipe name."""
    return cfg.run.label or cfg.name


def _pairs(cfg: RecipeConfig) -> list[tuple[str, str]]:
    return [
        (r, t)
        for r, row in cfg.data.allocation.items()
        for t, kind in row.items()
        if kind != "none"
    ]


def demo_jobs(pairs: list[tuple[str, str]]) -> list[tuple[list[str], list[str]]]:
    """``(robots, tasks)`` generator runs (each makes every robot x task of its lists) that
    together make exactly ``pairs``: robots that need the same tasks share one run, so an
    allocation that is a full robots x tasks table is one run, and a sparse one (a Few pair
    here, a robot with two tasks there) generates nothing outside it."""
    by_robot: dict[str, list[str]] = {}
    for robot, task in pairs:
        by_robot.setdefault(robot, [])
        if task not in by_robot[robot]:
            by_robot[robot].append(task)
    jobs: dict[tuple[str, ...], list[str]] = {}
    for robot, tasks in by_robot.items():
        jobs.setdefault(tuple(tasks), []).append(robot)
    return [(robots, list(tasks)) for tasks, robots in jobs.items()]


def check_demo_budget(cfg: RecipeConfig) -> None:
    """Refuse a K the generated demos cannot cover (the split would fail after minutes of
    generation)."""
    d, r = cfg.data, cfg.run
    if d.source != "demos" or not r.generate_demos:
        return
    per_pair = d.full_demos + r.demo_extra
    if (
        any(kind == "few" for row in d.allocation.values() for kind in row.values())
        and d.shots > per_pair
    ):
        raise ValueError(
            f"data.shots={d.shots}: a Few pair keeps its first K demos, but the run generates "
            f"data.full_demos + run.demo_extra = {per_pair} per pair; lower K or raise "
            "run.demo_extra"
        )


class RecipeRun:
    """Runs the steps of one recipe into its run directory, recording each in run.json.

    Args:
        cfg: the recipe's config.
        run_dir: its run folder (``run_dir_for``).
        progress: tqdm bars.
        dp: the DP baseline's config (``run.method=diffusion-policy``; from ``load_run_recipe``).
        stages_root: where shared stages live (default ``<run_dir>/../../_stages``).
    """

    def __init__(
        self,
        cfg: RecipeConfig,
        run_dir: Path,
        progress: bool = True,
        dp=None,
        stages_root: Path | None = None,
    ):
        if cfg.run.method == "diffusion-policy" and dp is None:
            raise ValueError(
                "run.method=diffusion-policy needs the baseline's config: load the recipe with "
                "motif_rl.config.loader.load_run_recipe(name, overrides) and pass dp="
            )
        if cfg.name in (STAGES_DIRNAME, "sweep"):
            raise ValueError(
                f"a recipe cannot be named {cfg.name!r}: <runs>/{cfg.name} holds the "
                f"{'shared stages' if cfg.name == STAGES_DIRNAME else 'sweep reports'}"
            )
        check_demo_budget(cfg)
        if cfg.run.method == "motif":  # a missing DINOv2/T5 folder: now, not after Stage I
            from motif_rl.encoders.factory import check_encoder_weights

            check_encoder_weights(cfg.predictor.encoders)
        self.cfg, self.dir, self.progress, self.dp = cfg, Path(run_dir), progress, dp
        self.stages_root = (
            Path(stages_root)
            if stages_root is not None
            else self.dir.parent.parent / STAGES_DIRNAME
        )
        self.dir.mkdir(parents=True, exist_ok=True)
        self.record_path = self.dir / "run.json"
        self.record = (
            json.loads(self.record_path.read_text()) if self.record_path.exists() else {"steps": {}}
        )
        self.record.update(
            recipe=cfg.name,
            method=method_label(cfg),
            config=to_dict(cfg),
            command=shlex.join(["motif-rl", *sys.argv[1:]]),
            stages_root=str(self.stages_root),
        )
        if dp is not None:
            self.record["baseline_dp"] = to_dict(dp)
        self._save()

    def _save(self) -> None:
        atomic_write_text(self.record_path, json.dumps(self.record, indent=2, sort_keys=True))

    def _step(self, name: str, fn):
        """A plain step (demos, eval): timed and recorded."""
        print(f"[run] == {name} ==", flush=True)
        t0 = time.perf_counter()
        out = fn()
        self.record["steps"][name] = {
            "output": str(out),
            "seconds": round(time.perf_counter() - t0, 1),
        }
        self._save()
        print(f"[run] {name}: {out} ({time.perf_counter() - t0:.0f} s)", flush=True)
        return out

    def _stage(self, name: str, spec, train) -> StageResult:
        """A content-addressed step: reuse or train into ``_stages/<name>/<hash>``."""
        print(f"[run] == {name} ({spec.hash}) ==", flush=True)
        result = run_stage(spec, self.stages_root, train)
        link_stage(self.dir, name, result.folder)
        self.record["steps"][name] = result.record()
        self._save()
        how = (
            "reused (trained before with the same inputs)"
            if result.reused
            else f"{result.seconds:.0f} s"
        )
        print(f"[run] {name}: {result.output} - {how}", flush=True)
        return result

    # -- steps ---------------------------------------------------------------------
    def demos(self) -> Path:
        """Generate the demos of the allocated pairs, and only those (:func:`demo_jobs`), into
        data.dataset_dir (nothing for pairs that have them)."""
        from motif_rl.demos.generate import GenerateConfig, generate

        d, r = self.cfg.data, self.cfg.run
        pairs, num = _pairs(self.cfg), d.full_demos + r.demo_extra
        root = Path(d.dataset_dir)
        lock = (
            self.stages_root
            / ".locks"
            / f"demos-{hashlib.sha256(str(root.resolve()).encode()).hexdigest()[:12]}.lock"
        )
        failed: dict = {}
        with folder_lock(lock, f"demo generation in {root}"):
            for robots, tasks in demo_jobs(pairs):  # the allocated pairs, nothing else
                if all(
                    _demos_present(root, robot, task, num, r.demo_seed, d.hold_steps)
                    for robot in robots
                    for task in tasks
                ):
                    continue
                gen = GenerateConfig(
                    out=root,
                    robots=robots,
                    tasks=tasks,
                    num=num,
                    seed=r.demo_seed,
                    workers=r.demo_workers,
                    hold_steps=d.hold_steps,
                    progress=self.progress,
                )
                failed.update(generate(gen))
        if failed:
            raise RuntimeError(
                "demo generation fell short: "
                + "; ".join(f"{a}/{b}: {e}" for (a, b), e in failed.items())
            )
        return root

    def render(self) -> StageResult | None:
        """RGB copy of the demos for vision encoders (None: no vision, or the dataset has the
        cameras)."""
        from motif_rl.recipes.rgb import missing_cameras, render_recipe_dataset, vision_cameras
        from motif_rl.recipes.stages import StageSpec

        cameras = vision_cameras(self.cfg)
        if not cameras or self.cfg.data.source != "demos":
            return None
        src = Path(self.cfg.data.dataset_dir).resolve()
        lacking = missing_cameras(src, _pairs(self.cfg), cameras)
        if not lacking:
            return None
        print(
            f"[run] the vision encoder needs {cameras}; {', '.join(lacking)} lack them: rendering",
            flush=True,
        )
        spec = StageSpec(
            "render", {"source": str(src), "pairs": sorted(f"{r}/{t}" for r, t in _pairs(self.cfg))}
        )
        # The render folder is shared by every K; each run renders (under the lock) what its
        # split needs.
        folder = spec.folder(self.stages_root)
        t0 = time.perf_counter()
        with folder_lock(folder / ".lock", f"render {spec.hash}"):
            out = render_recipe_dataset(self.cfg, src, folder / "dataset")
        result = StageResult(spec, folder, out, False, time.perf_counter() - t0, {})
        link_stage(self.dir, "render", folder)
        self.record["steps"]["render"] = result.record()
        self._save()
        return result

    def tokenizer(self) -> StageResult:
        from motif_rl.train.tokenizer import train_tokenizer

        spec, scfg = recipe_stage(self.cfg, "tokenizer")
        return self._stage(
            "tokenizer",
            spec,
            lambda out, resume: train_tokenizer(scfg, out, resume=resume, progress=self.progress),
        )

    def predictor(self, tokenizer: StageResult, data) -> StageResult:
        from motif_rl.train.predictor import train_predictor

        spec, scfg = recipe_stage(self.cfg, "predictor", tokenizer.spec.hash, data)
        return self._stage(
            "predictor",
            spec,
            lambda out, resume: train_predictor(
                scfg,
                scfg.predictor,
                out,
                tokenizer_checkpoint=tokenizer.output,
                resume=resume,
                progress=self.progress,
            ),
        )

    def policy(self, predictor: StageResult, data) -> StageResult:
        from motif_rl.policy.conditioning import load_conditioning
        from motif_rl.train.policy import train_policy

        spec, scfg = recipe_stage(self.cfg, "policy", predictor.spec.hash, data)
        return self._stage(
            "policy",
            spec,
            lambda out, resume: train_policy(
                scfg,
                scfg.policy,
                load_conditioning(predictor.output),
                out,
                resume=resume,
                progress=self.progress,
            ),
        )

    def baseline_dp(self) -> StageResult:
        from motif_rl.train.diffusion_policy import train_diffusion_policy

        spec, scfg = recipe_stage(self.cfg, "baseline_dp", extra={"baseline_dp": to_dict(self.dp)})
        return self._stage(
            "baseline_dp",
            spec,
            lambda out, resume: train_diffusion_policy(
                scfg, self.dp, out, resume=resume, progress=self.progress
            ),
        )

    def evaluate(self, policy: StageResult) -> Path:
        """``motif-rl eval`` of the trained policy on the recipe's pairs into ``<run>/eval``."""
        from motif_rl.eval.protocol import select_pairs
        from motif_rl.eval.runner import EvalRequest, run_evaluation
        from motif_rl.recipes.rgb import vision_cameras

        r = self.cfg.run
        allocation = {robot: dict(row) for robot, row in self.cfg.data.allocation.items()}
        policy_dir = str(policy.output)
        if r.method == "motif" and self.cfg.policy.motif == "ground_truth":
            from motif_rl.policy.oracle import write_oracle_checkpoint

            policy_dir = str(write_oracle_checkpoint(policy.output, policy.folder / "oracle"))
            print(
                "[run] policy.motif=ground_truth: motifs come from the expert's reference "
                "trajectory of each evaluation seed (motif_rl.policy.oracle)",
                flush=True,
            )
        metadata = {
            "method": method_label(self.cfg),
            "shots": self.cfg.data.shots,
            "recipe": self.cfg.name,
            "run_dir": str(self.dir),
            "stages": {k: v["hash"] for k, v in self.record["steps"].items() if "hash" in v},
        }
        request = EvalRequest(
            policy=policy_dir,
            pairs=select_pairs(r.eval_pairs, allocation),
            out=str(self.dir / "eval"),
            episodes=r.eval_episodes,
            workers=r.eval_workers,
            seed=r.eval_seed,
            video=r.eval_video,
            obs="rgb" if vision_cameras(self.cfg) else "state",
            allocation=allocation,
            metadata=metadata,
            test_time=self.test_time(),
            **({"num_envs": r.eval_num_envs} if r.eval_num_envs > 1 else {}),
        )
        results = run_evaluation(request, progress=self.progress)
        if results.get("errors"):
            failed = "; ".join(
                f"{e.get('pair')}: {str(e.get('message', '')).splitlines()[0]}"
                for e in results["errors"]
            )
            raise RuntimeError(
                f"evaluation failed for {len(results['errors'])} pair(s) ({failed}); details in "
                f"{request.out}/errors, rerun to retry them"
            )
        return Path(request.out)

    def test_time(self) -> dict:
        """The recipe's own test-time settings for its evaluation (``{"policy.actor.n_action_steps":
        12, ...}``): the stage checkpoint may have been trained by a run with other values, as
        they are not part of its hash (``motif_rl.recipes.stages.TEST_TIME_KEYS``)."""
        if self.cfg.run.method == "diffusion-policy":
            from motif_rl.baselines.rollout_settings import SETTINGS

            return SETTINGS.values(self.dp)
        from motif_rl.policy.rollout_settings import SETTINGS

        return SETTINGS.values(self.cfg.policy)

    def run(self) -> dict | None:
        """All steps in order; returns the evaluation results (None when run.eval is off)."""
        if self.cfg.data.source == "demos" and self.cfg.run.generate_demos:
            self._step("demos", self.demos)
        if self.cfg.run.method == "diffusion-policy":
            final = self.baseline_dp()
        else:
            rendered = self.render()
            data = (
                dataclasses.replace(self.cfg.data, dataset_dir=str(rendered.output))
                if rendered is not None
                else None
            )
            tok = self.tokenizer()
            pred = self.predictor(tok, data)
            final = self.policy(pred, data)
        if not self.cfg.run.eval:
            return None
        eval_dir = self._step("eval", lambda: self.evaluate(final))
        return json.loads((eval_dir / "results.json").read_text())


def _demos_present(
    root: Path, robot: str, task: str, num: int, seed: int, hold_steps: int = 0
) -> bool:
    """Whether ``root`` already holds ``num`` demos of the pair generated with base seed
    ``seed`` and ``hold_steps`` (other files go to the generator, which refuses them)."""
    from motif_rl.data.trajectory_file import pair_paths, read_json

    h5, js = pair_paths(root, robot, task)
    if not (h5.is_file() and js.is_file()):
        return False
    try:
        meta = read_json(js)
        gen = meta["motif"]["generation"]
        return (
            len(meta["episodes"]) >= num
            and int(gen["base_seed"]) == seed
            and int(gen.get("hold_steps", 0)) == hold_steps
        )
    except (KeyError, ValueError, TypeError):
        return False
