"""Held-out analysis of a trained tokenizer (``motif-rl analyze tokenizer CKPT``).

On validation windows (never trained on):
- reconstruction: masked MSE and R^2 = 1 - SSE / SST in canonical units (SST around the
  per-dimension mean of the real steps);
- codebook: usage histogram, perplexity exp(H), number of codes used;
- embodiment probe: a fresh linear classifier (softmax regression) on frozen per-token
  features, trained on half of the windows, scored on the other half (lower = more
  embodiment-invariant; chance = majority-class share);
- cross-embodiment retrieval: for a window of robot A and each other robot B that has
  windows of the same task, the nearest (cosine, mean-pooled z_e) window among all of B's
  windows must be on the same task within +-0.1 progress; with the chance rate of a random
  pick among B's windows;
- a 2-D PCA of the segment embeddings coloured by robot and by task (PNG).
"""

from __future__ import annotations

from pathlib import Path

import torch
import torch.nn.functional as F
from tensordict import TensorDict

from motif_rl import keys
from motif_rl.io import atomic_output, atomic_write_json
from motif_rl.tokenizer.loss import segment_embeddings, window_progress

RETRIEVAL_TOLERANCE = 0.1


def _names(ids: torch.Tensor, names: list[str]) -> list[str]:
    return [names[i] if 0 <= i < len(names) else str(i) for i in ids.tolist()]


@torch.no_grad()
def collect_windows(source, num_windows: int, seed: int, batch_size: int = 256) -> TensorDict:
    """``num_windows`` windows drawn from ``source`` with a generator seeded ``seed``."""
    gen = torch.Generator().manual_seed(seed)
    parts, n = [], 0
    while n < num_windows:
        b = source.sample(min(batch_size, num_windows - n), gen)
        parts.append(b)
        n += b.batch_size[0]
    return torch.cat(parts, 0)


@torch.no_grad()
def run_tokenizer(tokenizer, windows: TensorDict, batch_size: int = 512) -> dict[str, torch.Tensor]:
    tokenizer.eval()
    out = {"z_e": [], "z_q": [], "codes": [], "recon": []}
    for i in range(0, windows.batch_size[0], batch_size):
        b = windows[i : i + batch_size]
        z_e, z_q, codes, recon = tokenizer(
            b.get(keys.POSE_WINDOW), b.get(keys.WINDOW_PROGRESS), b.get(keys.WINDOW_MASK)
        )
        for k, v in zip(out, (z_e, z_q, codes, recon)):
            out[k].append(v)
    return {k: torch.cat(v) for k, v in out.items()}


def reconstruction_metrics(
    x: torch.Tensor, recon: torch.Tensor, mask: torch.Tensor
) -> dict[str, float]:
    """MSE and R^2 (pooled over dims, and per dim) over real steps; x, recon (N, T, D), mask
    (N, T)."""
    real = x[mask]  # (n, D)
    err = (recon[mask] - real).pow(2)
    sst = (real - real.mean(0)).pow(2)
    per_dim_sst, per_dim_sse = sst.sum(0), err.sum(0)
    return {
        "mse": float(err.mean()),
        "r2": float(1 - err.sum() / sst.sum().clamp_min(1e-12)),
        # None where a dim (almost) never varies in these windows: its R^2 says nothing
        "r2_per_dim": [
            None if v <= 1e-8 * len(real) else float(1 - e / v)
            for e, v in zip(per_dim_sse.tolist(), per_dim_sst.tolist())
        ],
        "mse_per_dim": [float(v) for v in err.mean(0)],
    }


def linear_probe(
    features: torch.Tensor, labels: torch.Tensor, groups: torch.Tensor, seed: int, steps: int = 300
) -> dict[str, float]:
    """Softmax regression features (n, F) -> labels (n,); train/test split by ``groups``
    (window ids).

    Full-batch LBFGS on standardised features with a small L2 penalty.
    """
    gen = torch.Generator().manual_seed(seed)
    uniq = groups.unique()
    perm = uniq[torch.randperm(len(uniq), generator=gen)]
    test_groups = perm[: len(perm) // 2]
    test = torch.isin(groups, test_groups)
    train = ~test
    mu, sd = features[train].mean(0), features[train].std(0).clamp_min(1e-6)
    f = (features - mu) / sd
    classes = int(labels.max()) + 1
    with torch.enable_grad():
        layer = torch.nn.Linear(f.shape[1], classes)
        opt = torch.optim.LBFGS(
            layer.parameters(), lr=0.5, max_iter=steps, line_search_fn="strong_wolfe"
        )

        def closure():
            opt.zero_grad()
            loss = (
                F.cross_entropy(layer(f[train]), labels[train]) + 1e-4 * layer.weight.pow(2).sum()
            )
            loss.backward()
            return loss

        opt.step(closure)
    with torch.no_grad():
        pred = layer(f).argmax(-1)
    counts = torch.bincount(labels[test], minlength=classes).float()
    return {
        "train_accuracy": float((pred[train] == labels[train]).float().mean()),
        "test_accuracy": float((pred[test] == labels[test]).float().mean()),
        "chance": float(counts.max() / counts.sum()),
    }


def cross_embodiment_retrieval(
    emb: torch.Tensor,
    robot: torch.Tensor,
    task: torch.Tensor,
    progress: torch.Tensor,
    tol: float = RETRIEVAL_TOLERANCE,
) -> dict[str, float]:
    """Hit rate of nearest-neighbour retrieval across robots (see module docstring), and its
    chance rate."""
    sim = emb @ emb.t()
    hits, chance, n = 0.0, 0.0, 0
    for a in robot.unique().tolist():
        for b in robot.unique().tolist():
            if a == b:
                continue
            qa = (robot == a).nonzero().squeeze(1)
            cb = (robot == b).nonzero().squeeze(1)
            queries = qa[torch.isin(task[qa], task[cb])]
            if len(queries) == 0:
                continue
            nearest = cb[sim[queries][:, cb].argmax(1)]
            ok = (task[nearest] == task[queries]) & (
                (progress[nearest] - progress[queries]).abs() <= tol
            )
            good = (task[cb][None, :] == task[queries][:, None]) & (
                (progress[cb][None, :] - progress[queries][:, None]).abs() <= tol
            )
            hits += float(ok.sum())
            chance += float(good.float().mean(1).sum())
            n += len(queries)
    return {"accuracy": hits / max(n, 1), "chance": chance / max(n, 1), "queries": n}


def pca_2d(x: torch.Tensor) -> torch.Tensor:
    xc = x - x.mean(0)
    _, _, v = torch.linalg.svd(xc, full_matrices=False)
    return xc @ v[:2].t()


def _save_fig(fig, path: Path) -> None:
    with atomic_output(path, suffix=path.suffix) as tmp:
        fig.savefig(tmp, dpi=120, bbox_inches="tight")


def plot_usage(counts: torch.Tensor, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3))
    ax.bar(range(len(counts)), counts.tolist(), width=1.0)
    ax.set_xlabel("code index")
    ax.set_ylabel("assignments")
    ax.set_title(title)
    _save_fig(fig, path)
    plt.close(fig)


def plot_embeddings(xy: torch.Tensor, robots: list[str], tasks: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    for ax, labels, title in ((axes[0], robots, "by robot"), (axes[1], tasks, "by task")):
        for name in sorted(set(labels)):
            sel = torch.tensor([lab == name for lab in labels])
            ax.scatter(xy[sel, 0], xy[sel, 1], s=4, alpha=0.6, label=name)
        ax.set_title(f"segment embeddings (PCA), {title}")
        ax.legend(markerscale=3, fontsize=8)
    _save_fig(fig, path)
    plt.close(fig)


def analyze_windows(
    tokenizer,
    windows: TensorDict,
    out_dir: Path | None,
    seed: int = 0,
    robot_names: list[str] | None = None,
    task_names: list[str] | None = None,
    extra: dict | None = None,
) -> dict:
    """All metrics for ``windows`` (held-out); writes report.json (+ ``extra``) and the PNGs into
    ``out_dir``."""
    res = run_tokenizer(tokenizer, windows)
    x, mask = windows.get(keys.POSE_WINDOW), windows.get(keys.WINDOW_MASK).bool()
    robot, task = (
        windows.get(keys.ROBOT_ID).reshape(-1).long(),
        windows.get(keys.TASK_ID).reshape(-1).long(),
    )
    progress = window_progress(windows.get(keys.WINDOW_PROGRESS), mask)
    N, M = res["codes"].shape
    K = tokenizer.quantizer.num_codes
    counts = torch.bincount(res["codes"].reshape(-1), minlength=K)
    probs = counts.float() / counts.sum()
    token_groups = torch.arange(N).repeat_interleave(M)
    token_robot = robot.repeat_interleave(M)
    emb = segment_embeddings(res["z_e"])
    report = {
        **(extra or {}),
        "windows": N,
        "reconstruction": reconstruction_metrics(x, res["recon"], mask),
        "codebook": {
            "size": K,
            "perplexity": float(torch.exp(-(probs[probs > 0] * probs[probs > 0].log()).sum())),
            "used_codes": int((counts > 0).sum()),
            "counts": counts.tolist(),
        },
        "embodiment_probe": {
            "z_q_tokens": linear_probe(
                res["z_q"].reshape(N * M, -1), token_robot, token_groups, seed
            ),
            "z_e_tokens": linear_probe(
                res["z_e"].reshape(N * M, -1), token_robot, token_groups, seed
            ),
        },
        "retrieval": cross_embodiment_retrieval(emb, robot, task, progress),
    }
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        plot_usage(
            counts,
            out_dir / "codebook_usage.png",
            f"codebook usage (perplexity {report['codebook']['perplexity']:.1f} / {K})",
        )
        robots = _names(robot, robot_names or [])
        tasks = _names(task, task_names or [])
        plot_embeddings(pca_2d(emb), robots, tasks, out_dir / "embeddings_pca.png")
        atomic_write_json(out_dir / "report.json", report, indent=2)
        report["files"] = [
            str(out_dir / n) for n in ("report.json", "codebook_usage.png", "embeddings_pca.png")
        ]
    return report


def analyze_tokenizer(
    checkpoint: str | Path,
    out_dir: Path | None = None,
    num_windows: int = 2048,
    seed: int = 0,
    source=None,
) -> dict:
    """Load a tokenizer checkpoint and analyse it on the validation windows of its own data
    config."""
    from motif_rl.config import DataConfig
    from motif_rl.config.overrides import from_dict
    from motif_rl.data.sources import make_sources
    from motif_rl.embodiment import list_embodiments
    from motif_rl.envs.spec import list_tasks
    from motif_rl.tokenizer.pretrained import load_tokenizer

    tokenizer, _, ckpt = load_tokenizer(checkpoint)
    split = "given source"
    if source is None:
        data = from_dict(DataConfig, ckpt.config["data"], prefix="data.")
        _, source = make_sources(data, "tokenizer", gripper_channel=tokenizer.cfg.gripper_channel)
        split = (
            "val" if data.val_fraction > 0 else "train (data.val_fraction=0: no held-out episodes)"
        )
    windows = collect_windows(source, num_windows, seed)
    out_dir = Path(out_dir) if out_dir is not None else ckpt.path / "analysis"
    extra = {
        "checkpoint": str(ckpt.path),
        "step": ckpt.manifest.get("step"),
        "split": split,
        "seed": seed,
    }
    return analyze_windows(
        tokenizer, windows, out_dir, seed, list_embodiments(), list_tasks(), extra=extra
    )


def format_report(report: dict) -> str:
    r, c, p, q = (
        report["reconstruction"],
        report["codebook"],
        report["embodiment_probe"],
        report["retrieval"],
    )
    lines = [
        f"windows analysed        {report['windows']}",
        f"reconstruction          MSE {r['mse']:.6f}  R^2 {r['r2']:.4f}",
        f"codebook                perplexity {c['perplexity']:.1f} / {c['size']}, "
        f"{c['used_codes']} codes used",
        f"embodiment probe (z_q)  test acc {p['z_q_tokens']['test_accuracy']:.3f} (chance "
        f"{p['z_q_tokens']['chance']:.3f})",
        f"embodiment probe (z_e)  test acc {p['z_e_tokens']['test_accuracy']:.3f} (chance "
        f"{p['z_e_tokens']['chance']:.3f})",
        f"cross-emb. retrieval    {q['accuracy']:.3f} (random pick {q['chance']:.3f}, "
        f"{q['queries']} queries)",
    ]
    lines += [f"wrote                   {f}" for f in report.get("files", [])]
    return "\n".join(lines)
