"""Share of a Stage III training step spent in the frozen Stage II conditioning (cpu preset).

    python bench/conditioning_share.py [--steps 30] [key=value ...]   # quickstart recipe overrides

One step = draw a window batch (batch 64) + run the frozen conditioning (context encoders,
perceiver, codebook) + the flow loss forward/backward/AdamW step of the policy, 1 torch thread,
on a small generated dataset. Caching the conditioning per dataset can save at most its share.
Prints ``RESULT conditioning_step_fraction=...`` (conditioning / whole step) and the ms of each.
"""

from __future__ import annotations

import argparse
import tempfile
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=30, help="timed steps (after 10 warm-up steps)")
    ap.add_argument(
        "overrides", nargs="*", metavar="key=value", help="e.g. policy.model.context=stage2"
    )
    args = ap.parse_args()
    import os

    import torch

    torch.set_num_threads(1)
    os.environ.setdefault("MOTIF_HOME", tempfile.mkdtemp(prefix="motif-bench-"))
    from motif_rl.config import load_recipe
    from motif_rl.data.sources import make_sources
    from motif_rl.encoders import build_context_encoder
    from motif_rl.policy.conditioning import Conditioning, condition
    from motif_rl.policy.flow import FlowMatching
    from motif_rl.policy.loss import FlowPolicyLoss
    from motif_rl.policy.model import MotifFlowPolicy
    from motif_rl.predictor.model import MotifPredictor
    from motif_rl.tokenizer.model import MotifTokenizer
    from motif_rl.train.policy import policy_shapes

    cfg = load_recipe("quickstart", ["data.source=synthetic", *args.overrides])
    enc = cfg.predictor.encoders
    tok = MotifTokenizer(cfg.tokenizer.model, cfg.data.window_size)
    cond = Conditioning(
        build_context_encoder(enc),
        MotifPredictor(cfg.predictor.model, enc.context_dim, cfg.tokenizer.model.latent_dim),
        tok,
    )
    module = cond.module("predicted")
    train, _ = make_sources(cfg.data, "policy", progress=False)
    shapes = policy_shapes(cfg, cfg.policy, cond, list(cfg.data.allocation))
    policy = MotifFlowPolicy(cfg.policy.model, shapes, cfg.policy.flow.num_buckets)
    loss = FlowPolicyLoss(policy, FlowMatching.from_config(cfg.policy.flow))
    opt = torch.optim.AdamW(policy.parameters(), lr=1e-3)
    gen = torch.Generator().manual_seed(0)
    spent = {"sample": 0.0, "conditioning": 0.0, "policy": 0.0}
    for i in range(10 + args.steps):
        t0 = time.perf_counter()
        batch = train.sample(cfg.policy.train.batch_size, gen)
        t1 = time.perf_counter()
        batch = condition(module, batch)
        t2 = time.perf_counter()
        total = sum(v for k, v in loss(batch).items() if k.startswith("loss_"))
        opt.zero_grad()
        total.backward()
        opt.step()
        t3 = time.perf_counter()
        if i >= 10:
            for k, dt in zip(spent, (t1 - t0, t2 - t1, t3 - t2)):
                spent[k] += dt
    ms = {k: 1000 * v / args.steps for k, v in spent.items()}
    print(", ".join(f"{k} {v:.1f} ms" for k, v in ms.items()), "per step")
    print(f"RESULT conditioning_step_fraction={ms['conditioning'] / sum(ms.values()):.3f}")


if __name__ == "__main__":
    main()
