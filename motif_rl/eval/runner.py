"""``motif-rl eval``: roll a policy out in each requested pair with TorchRL collectors.

One worker process per pair (up to ``workers`` at once): a crash or a hang in one pair's
simulator is recorded with the pair and seed, and the other pairs go on. Inside a
worker, a torchrl ``Collector`` runs the pair's episodes, one batch per episode:

    seeds  = eval_seed(seed, 0 .. episodes-1)       (disjoint from demo seeds)
    env    = make_env(robot, task, ignore_terminations=True, episode_seeds=seeds)
    batch  = T = max_episode_steps frames = one whole episode
    success_once = batch["next", "success_once"][-1]   success_at_end = batch["next", "success"][-1]

With ``num_envs > 1`` (CUDA only) the env is ManiSkill's GPU-parallel sim and one batch
holds ``num_envs`` whole episodes side by side, (num_envs, T); the same wrapper and collector.
``motif_rl.eval.distributed`` spreads the pairs over torchrun ranks (``evaluate_pairs`` per rank).

Episodes run to the time limit (success does not end them) so that both the paper's
criterion (``success_once``) and ``success_at_end`` are measured. Each finished pair is
written to its own file and never rewritten; rerunning the same command resumes. One
evaluation at a time per output dir: ``run_evaluation`` holds ``<out>/.lock`` (a second one
waits, saying so, then resumes: it finds the pairs finished).
"""

from __future__ import annotations

import multiprocessing as mp
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path

from motif_rl.eval.metrics import EpisodeOutcome


@dataclass
class EvalRequest:
    """One evaluation run."""

    # "random", "hold" or a policy checkpoint directory.
    policy: str
    # (robot, task) pairs to evaluate, in table order.
    pairs: list[tuple[str, str]]
    # Output directory (results.json, per-pair files, videos).
    out: str
    # Episodes per pair (the paper: 50).
    episodes: int = 50
    # Pairs evaluated at the same time, each in its own process.
    workers: int = 1
    # Envs of a pair stepped together in one process: > 1 is ManiSkill's GPU sim (physx_cuda,
    # needs CUDA).
    num_envs: int = 1
    # Base evaluation seed: episode i of a pair uses motif_rl.seeds.eval_seed(seed, i).
    seed: int = 0
    # Episodes per pair to save as MP4 (the first ones).
    video: int = 0
    # Observation mode of the envs ("state" or "rgb").
    obs: str = "state"
    # Seconds a pair may take before its worker is considered hung and stopped.
    pair_timeout_s: float = 3600.0
    # Replace another run's results in ``out``.
    overwrite: bool = False
    # Few/full allocation (robot -> task -> kind); default: the policy's, else paper Table 2a.
    allocation: dict | None = None
    # "module:function" building the TorchRL env of a pair (tests swap in fakes).
    env_factory: str = "motif_rl.envs:make_env"
    # Free-form facts stored in results.json (method name, shots, ...).
    metadata: dict = field(default_factory=dict)
    # Test-time settings passed to the policy's loader, {dotted key: value} (e.g.
    # {"policy.actor.n_action_steps": 4} for a MOTIF checkpoint, motif_rl.policy.rollout_settings;
    # {"baseline_dp.sampler": "ddpm"} for the DP baseline, motif_rl.baselines.rollout_settings);
    # {}: the checkpoint's own. Part of the identity and recorded in results.json's
    # metadata.test_time.
    test_time: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {self.episodes}")
        if self.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {self.workers}")
        if self.num_envs < 1:
            raise ValueError(f"--num-envs must be >= 1, got {self.num_envs}")
        if self.num_envs > 1:
            import torch

            if not torch.cuda.is_available():
                raise ValueError(
                    f"--num-envs {self.num_envs} needs CUDA (ManiSkill's GPU sim, physx_cuda); on "
                    "a CPU use --num-envs 1 and more --workers"
                )
        if self.video < 0 or self.video > self.episodes:
            raise ValueError(f"--video must be in [0, episodes={self.episodes}], got {self.video}")
        if self.seed < 0:
            raise ValueError(f"--seed must be >= 0, got {self.seed}")
        if not self.pairs:
            raise ValueError("no pairs to evaluate")
        if not isinstance(self.test_time, dict):
            raise ValueError(
                f"test_time must be a {{dotted key: value}} dict, got {self.test_time!r}"
            )
        if self.test_time:  # typed and sorted: the identity compares them
            from motif_rl.eval.policies import check_test_time

            self.test_time = check_test_time(self.test_time)  # ConfigError: not a setting

    def identity(self) -> dict:
        """What must match for a rerun to resume this output dir."""
        from motif_rl.eval.policies import describe_policy

        gpu_sim = (
            {"sim_backend": "physx_cuda"} if self.num_envs > 1 else {}
        )  # GPU physics differs from CPU physics
        # only when given: runs without settings keep the identity they always had (resume)
        settings = {"test_time": dict(self.test_time)} if self.test_time else {}
        return {
            **describe_policy(self.policy),
            "episodes": self.episodes,
            "seed": self.seed,
            "obs": self.obs,
            **gpu_sim,
            **settings,
        }


def _resolve(target: str):
    import importlib

    module, name = target.split(":")
    return getattr(importlib.import_module(module), name)


def rollout_pair(request: EvalRequest, robot: str, task: str) -> list[EpisodeOutcome]:
    """Evaluate one pair in this process; returns its episode outcomes."""
    import torch
    from torchrl.collectors import Collector
    from torchrl.envs import InitTracker, TransformedEnv
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from motif_rl import keys
    from motif_rl.eval.policies import load_policy
    from motif_rl.seeds import eval_seed

    torch.set_num_threads(1)
    seeds = [eval_seed(request.seed, i) for i in range(request.episodes)]
    make_pair_env = _resolve(request.env_factory)

    def make_env(*args, **kwargs):
        # InitTracker adds `is_init`: chunked actors re-plan on it (a no-op for the others).
        return TransformedEnv(make_pair_env(*args, **kwargs), InitTracker())

    records: list[EpisodeOutcome] = []

    def record(td, seed: int) -> EpisodeOutcome:
        nxt = td["next"]
        return EpisodeOutcome(
            robot=robot,
            task=task,
            seed=seed,
            success_once=bool(nxt[keys.SUCCESS_ONCE][..., -1, :].any()),
            success_at_end=bool(nxt[keys.SUCCESS][..., -1, :].any()),
            length=int(td.shape[-1]),
            episode_return=float(nxt[keys.REWARD].sum()),
        )

    # Videos: the first `video` episodes, stepped by hand so each frame can be rendered.
    if request.video:
        from motif_rl.eval.video import write_video

        env = make_env(
            robot,
            task,
            obs=request.obs,
            ignore_terminations=True,
            episode_seeds=seeds[: request.video],
            render_mode="rgb_array",
        )
        policy = load_policy(request.policy, robot, env, test_time=request.test_time)
        steps = env.pair_spec.max_episode_steps
        for seed in seeds[: request.video]:
            frames: list = []

            def grab(e, _td, frames=frames):
                frames.append(e.maniskill_env.render()[0].cpu().numpy())

            with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
                td = env.rollout(steps, policy, callback=grab, break_when_any_done=False)
            rec = record(td[0], seed)
            records.append(rec)
            write_video(Path(request.out) / "videos", robot, task, seed, frames, rec.success_once)
        env.close()

    rest = seeds[request.video :]
    if rest:
        # num_envs > 1 (GPU sim): one batch = num_envs whole episodes side by side; the last
        # round is filled up with further eval seeds whose episodes are not recorded.
        n = request.num_envs
        fill = [eval_seed(request.seed, request.episodes + i) for i in range(-len(rest) % n)]
        env = make_env(
            robot,
            task,
            obs=request.obs,
            ignore_terminations=True,
            episode_seeds=rest + fill,
            **({"num_envs": n} if n > 1 else {}),
        )
        steps = env.pair_spec.max_episode_steps
        policy = load_policy(request.policy, robot, env, test_time=request.test_time)
        if n > 1 and isinstance(policy, torch.nn.Module):
            policy = policy.to(env.device)  # act where the GPU sim is
        collector = Collector(
            env,
            policy,
            frames_per_batch=steps * n,
            total_frames=steps * (len(rest) + len(fill)),
            exploration_type=ExplorationType.DETERMINISTIC,
        )
        try:
            for batch in collector:  # (n, T)
                for i in range(min(n, len(rest) - (len(records) - request.video))):
                    seed = int(batch[keys.EPISODE_SEED][i, 0])
                    if seed != rest[len(records) - request.video]:
                        raise RuntimeError(
                            f"{robot}/{task}: collector batch is not one whole episode (seed "
                            f"{seed})"
                        )
                    records.append(record(batch[i], seed))
        finally:
            collector.shutdown()
    return records


def _pair_worker(request_dict: dict, robot: str, task: str, few: bool) -> None:
    """Process entry point: evaluate a pair and save it, or save the error."""
    from motif_rl.eval.resume import save_pair, save_pair_error

    request = EvalRequest(**request_dict)
    try:
        save_pair(request.out, rollout_pair(request, robot, task), few=few)
    except Exception as err:  # reported with the pair; the parent carries on with the others
        save_pair_error(
            request.out,
            robot,
            task,
            None,
            f"{type(err).__name__}: {err}\n{traceback.format_exc(limit=5)}",
        )
        raise SystemExit(1) from None


def evaluate_pairs(
    request: EvalRequest,
    todo: list[tuple[str, str]],
    allocation: dict,
    progress: bool = True,
    total: int | None = None,
) -> None:
    """Evaluate the pairs ``todo`` into ``request.out``, each in its own process
    (``request.workers`` at a time); ``total``: pairs of the whole run, for the progress bar."""
    from motif_rl.eval.protocol import is_few
    from motif_rl.eval.resume import save_pair_error
    from motif_rl.progress import progress_bar

    out = Path(request.out)
    todo = list(todo)
    total = len(todo) if total is None else total
    ctx = mp.get_context("spawn")  # fresh interpreters: a simulator crash stays in its process
    running: dict[tuple[str, str], tuple[mp.Process, float]] = {}
    bar = progress_bar(
        total=total, initial=total - len(todo), desc="eval pairs", disable=not progress
    )
    while todo or running:
        while todo and len(running) < request.workers:
            robot, task = todo.pop(0)
            proc = ctx.Process(
                target=_pair_worker,
                args=(asdict(request), robot, task, is_few(allocation, robot, task)),
                daemon=True,
            )
            proc.start()
            running[(robot, task)] = (proc, time.monotonic())
        time.sleep(0.2)
        for (robot, task), (proc, started) in list(running.items()):
            timed_out = time.monotonic() - started > request.pair_timeout_s
            if proc.is_alive() and not timed_out:
                continue
            if timed_out and proc.is_alive():
                proc.kill()
                proc.join()
                save_pair_error(
                    out,
                    robot,
                    task,
                    None,
                    f"hung: no result after {request.pair_timeout_s:.0f} s, worker stopped",
                )
            elif proc.exitcode not in (0, 1):  # 1: the worker saved its own error
                save_pair_error(out, robot, task, None, f"worker died (exit code {proc.exitcode})")
            del running[(robot, task)]
            bar.update(1)
            bar.set_postfix_str(f"{robot}/{task}")
    bar.close()


def run_evaluation(request: EvalRequest, progress: bool = True) -> dict:
    """Evaluate every pending pair and (re)write the run's reports; returns results.json's dict."""
    from motif_rl.eval.policies import policy_allocation
    from motif_rl.eval.protocol import PAPER_ALLOCATION, check_pairs
    from motif_rl.eval.resume import claim_output_dir, pending_pairs
    from motif_rl.io import folder_lock, output_folder

    allocation = request.allocation or policy_allocation(request.policy) or PAPER_ALLOCATION
    check_pairs(allocation, request.pairs)
    out = output_folder(request.out)
    with folder_lock(out / ".lock", f"evaluation into {out}", prefix="[eval]"):
        claim_output_dir(out, request.identity(), overwrite=request.overwrite)
        evaluate_pairs(
            request,
            pending_pairs(out, request.pairs),
            allocation,
            progress,
            total=len(request.pairs),
        )
        return write_reports(request, allocation)


def write_reports(request: EvalRequest, allocation: dict) -> dict:
    """Rebuild results.json (+ tables, plots) from the finished pairs in ``request.out``; returns
    it."""
    from motif_rl.eval.policies import describe_policy
    from motif_rl.eval.report import write_run_report
    from motif_rl.eval.resume import rebuild_results

    out = Path(request.out)
    described = describe_policy(request.policy)
    method = request.metadata.get("method") or described.get("stage") or described["policy"]
    metadata = {
        **request.metadata,
        "method": method,
        "policy": request.policy,
        "episodes": request.episodes,
        "seed": request.seed,
        **({"test_time": dict(request.test_time)} if request.test_time else {}),
    }
    results = rebuild_results(out, allocation, metadata)
    write_run_report(out, results)
    return results
