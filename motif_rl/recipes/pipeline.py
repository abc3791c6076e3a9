"""``motif-rl run``: one recipe end to end, resumable step by step.

    demos      -> data.dataset_dir            (generated when missing; the generator resumes)
    tokenizer  -> <run>/tokenizer             Stage I
    predictor  -> <run>/predictor             Stage II (frozen Stage I)
    policy     -> <run>/policy                Stage III (frozen Stage II)
    eval       -> <run>/eval                  results.json / .md / .csv, plots, videos

The run directory is ``runs/<recipe name>/<hash of the full config>``: the same recipe and
overrides always land in the same folder, so rerunning an interrupted run continues it
(each stage resumes from its last checkpoint and a finished stage returns at once), and a
changed config never mixes with old outputs. ``<run>/run.json`` records the config, the
command, and each step's output.
"""

from __future__ import annotations

import hashlib
import json
import shlex
import sys
import time
from pathlib import Path

from motif_rl.config.overrides import to_dict
from motif_rl.config.schema import RecipeConfig
from motif_rl.eval.results import atomic_write_text


def run_dir_for(cfg: RecipeConfig, root: str | Path = "runs") -> Path:
    """``<root>/<name>/<sha256(config)[:10]>``."""
    digest = hashlib.sha256(json.dumps(to_dict(cfg), sort_keys=True).encode()).hexdigest()[:10]
    return Path(root) / cfg.name / digest


def _pairs(cfg: RecipeConfig) -> list[tuple[str, str]]:
    return [(r, t) for r, row in cfg.data.allocation.items() for t, kind in row.items() if kind != "none"]


class RecipeRun:
    """Runs the steps of one recipe into its run directory, recording each in run.json."""

    def __init__(self, cfg: RecipeConfig, run_dir: Path, progress: bool = True):
        self.cfg, self.dir, self.progress = cfg, Path(run_dir), progress
        self.dir.mkdir(parents=True, exist_ok=True)
        self.record_path = self.dir / "run.json"
        self.record = json.loads(self.record_path.read_text()) if self.record_path.exists() else {"steps": {}}
        self.record.update(recipe=cfg.name, config=to_dict(cfg), command=shlex.join(["motif-rl", *sys.argv[1:]]))
        self._save()

    def _save(self) -> None:
        atomic_write_text(self.record_path, json.dumps(self.record, indent=2, sort_keys=True))

    def _step(self, name: str, fn):
        print(f"[run] == {name} ==", flush=True)
        t0 = time.perf_counter()
        out = fn()
        self.record["steps"][name] = {"output": str(out), "seconds": round(time.perf_counter() - t0, 1)}
        self._save()
        print(f"[run] {name}: {out} ({time.perf_counter() - t0:.0f} s)", flush=True)
        return out

    # -- steps ---------------------------------------------------------------------
    def demos(self) -> Path:
        from motif_rl.demos.generate import GenerateConfig, generate

        d, r = self.cfg.data, self.cfg.run
        pairs = _pairs(self.cfg)
        robots = list(dict.fromkeys(p[0] for p in pairs))
        tasks = list(dict.fromkeys(p[1] for p in pairs))
        gen = GenerateConfig(out=Path(d.dataset_dir), robots=robots, tasks=tasks, num=d.full_demos + r.demo_extra, seed=r.demo_seed, workers=r.demo_workers)
        failed = generate(gen)
        if failed:
            raise RuntimeError("demo generation fell short: " + "; ".join(f"{a}/{b}: {e}" for (a, b), e in failed.items()))
        return Path(d.dataset_dir)

    def tokenizer(self) -> Path:
        from motif_rl.train.tokenizer import train_tokenizer

        out = self.dir / "tokenizer"
        return train_tokenizer(self.cfg, out, resume=(out / "checkpoints").exists(), progress=self.progress)

    def predictor(self, tokenizer_ckpt: Path) -> Path:
        from motif_rl.predictor.train import train_predictor

        out = self.dir / "predictor"
        return train_predictor(self.cfg, self.cfg.predictor, out, tokenizer_checkpoint=tokenizer_ckpt, resume=(out / "checkpoints").exists(), progress=self.progress)

    def policy(self, predictor_ckpt: Path) -> Path:
        from motif_rl.policy.conditioning import load_conditioning
        from motif_rl.policy.train import train_policy

        out = self.dir / "policy"
        conditioning = load_conditioning(predictor_ckpt)
        return train_policy(self.cfg, self.cfg.policy, conditioning, out, resume=(out / "checkpoints").exists(), progress=self.progress)

    def evaluate(self, policy_ckpt: Path) -> Path:
        from motif_rl.eval.protocol import select_pairs
        from motif_rl.eval.runner import EvalRequest, run_evaluation

        r = self.cfg.run
        allocation = {robot: dict(row) for robot, row in self.cfg.data.allocation.items()}
        request = EvalRequest(
            policy=str(policy_ckpt), pairs=select_pairs(r.eval_pairs, allocation), out=str(self.dir / "eval"), episodes=r.eval_episodes,
            workers=r.eval_workers, seed=r.eval_seed, video=r.eval_video, allocation=allocation,
            metadata={"method": f"MOTIF ({self.cfg.policy.motif} motifs)" if self.cfg.policy.motif != "none" else "no-motif", "shots": self.cfg.data.shots, "recipe": self.cfg.name},
        )
        run_evaluation(request, progress=self.progress)
        return Path(request.out)

    def run(self) -> dict | None:
        """All steps in order; returns the evaluation results (None when run.eval is off)."""
        if self.cfg.data.source == "demos" and self.cfg.run.generate_demos:
            self._step("demos", self.demos)
        tok = self._step("tokenizer", self.tokenizer)
        pred = self._step("predictor", lambda: self.predictor(tok))
        pol = self._step("policy", lambda: self.policy(pred))
        if not self.cfg.run.eval:
            return None
        eval_dir = self._step("eval", lambda: self.evaluate(pol))
        return json.loads((eval_dir / "results.json").read_text())
