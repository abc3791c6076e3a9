"""Per-batch CPU latency of each Stage II context-encoder option (and of the resampler).

Random weights where no weights can be downloaded (T5-base- and DINOv2-sized configs built
from ``transformers`` configs; the speed of a forward does not depend on the weight values);
the packaged all-MiniLM-L6-v2 loads its real weights. Language encoders run ONCE per
instruction set (the table is cached), so they are timed for encoding the 6 task
instructions; per step the language cost is a table lookup.

    .venv/bin/python bench/encoders.py [--threads 1] [--batch 128] [--image-batch 8] [--quick]

``--quick`` skips DINOv2-base and T5-base. Ends with ``RESULT name=value`` lines (milliseconds).
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch


def median_ms(fn, reps: int, warmup: int = 1) -> float:
    with torch.no_grad():
        for _ in range(warmup):
            fn()
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            fn()
            times.append((time.perf_counter() - t0) * 1000)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    parser.add_argument(
        "--batch",
        type=int,
        default=128,
        help="batch of state/lookup/perceiver timings (the Stage II batch)",
    )
    parser.add_argument(
        "--image-batch", type=int, default=8, help="observations per image batch (x 2 cameras)"
    )
    parser.add_argument("--reps", type=int, default=5, help="timed repetitions (median reported)")
    parser.add_argument("--quick", action="store_true", help="skip the base-sized DINOv2 and T5")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)

    from motif_rl import keys
    from motif_rl.encoders import (
        Dinov2ImageEncoder,
        InstructionEncoder,
        MultiCameraEncoder,
        SmallCNNImageEncoder,
        TaskStateEncoder,
        instruction_texts,
    )
    from motif_rl.nn.perceiver import PerceiverResampler

    B, Bi = args.batch, args.image_batch
    results: dict[str, float] = {}
    texts = instruction_texts()

    state = TaskStateEncoder(64, 64).eval()
    ts, tm = torch.randn(B, 3, 7), torch.ones(B, 3, dtype=torch.bool)
    results["state_encoder_ms"] = median_ms(lambda: state(ts, tm), args.reps * 4)

    fixed = InstructionEncoder.build("fixed", texts, dim=32)
    ids = torch.randint(0, len(texts), (B,))
    results["language_lookup_ms"] = median_ms(lambda: fixed(ids), args.reps * 4)
    results["fixed_encode_set_ms"] = median_ms(
        lambda: InstructionEncoder.build("fixed", texts, dim=32), args.reps
    )

    from motif_rl.encoders.language import encode_t5, load_minilm

    t0 = time.perf_counter()
    minilm = load_minilm()
    results["minilm_load_ms"] = (time.perf_counter() - t0) * 1000
    ordered = [texts[i] for i in sorted(texts)]
    results["minilm_encode_set_ms"] = median_ms(
        lambda: minilm.encode(ordered, convert_to_numpy=True), args.reps
    )
    results["minilm_encode_batch_uncached_ms"] = median_ms(
        lambda: minilm.encode([ordered[i] for i in ids.tolist()], convert_to_numpy=True), 2
    )

    from transformers import ByT5Tokenizer, Dinov2Config, Dinov2Model, T5Config, T5EncoderModel

    # T5-base sizes; ByT5's byte tokenizer (t5's sentencepiece needs files): longer sequences, so
    # pessimistic.
    if not args.quick:
        t5 = T5EncoderModel(
            T5Config(d_model=768, d_kv=64, d_ff=3072, num_layers=12, num_heads=12, vocab_size=384)
        ).eval()
        tok = ByT5Tokenizer()
        results["t5_base_encode_set_ms"] = median_ms(lambda: encode_t5(ordered, t5, tok), args.reps)
        del t5

    cnn = MultiCameraEncoder(
        SmallCNNImageEncoder(64, 32, 64), [keys.RGB_BASE, keys.RGB_WRIST]
    ).eval()
    imgs = [torch.randint(0, 256, (Bi, 128, 128, 3), dtype=torch.uint8) for _ in range(2)]
    results["cnn_encoder_ms"] = median_ms(lambda: cnn(*imgs), args.reps)

    sizes = (
        {"dinov2_small_ms": (384, 6)}
        if args.quick
        else {"dinov2_small_ms": (384, 6), "dinov2_base_ms": (768, 12)}
    )
    for name, (hidden, heads) in sizes.items():
        model = Dinov2Model(
            Dinov2Config(
                hidden_size=hidden,
                num_hidden_layers=12,
                num_attention_heads=heads,
                intermediate_size=4 * hidden,
                image_size=224,
                patch_size=14,
            )
        )
        dino = MultiCameraEncoder(
            Dinov2ImageEncoder(model, 224), [keys.RGB_BASE, keys.RGB_WRIST]
        ).eval()
        results[name] = median_ms(lambda dino=dino: dino(*imgs), max(2, args.reps // 2))
        del dino, model

    ctx = torch.randn(B, 4, 64)
    cpu_perc = PerceiverResampler(
        64, 64, dim=64, depth=2, heads=4, dim_head=16, num_latents=16
    ).eval()
    results["perceiver_cpu_ms"] = median_ms(lambda: cpu_perc(ctx), args.reps * 2)
    paper_ctx = torch.randn(
        B, 2 * 257 + 12, 512
    )  # 2 cameras x (CLS + 16x16 patches) + ~12 T5 tokens
    paper_perc = PerceiverResampler(
        512, 256, dim=512, depth=6, heads=8, dim_head=64, num_latents=16
    ).eval()
    results["perceiver_paper_ms"] = median_ms(lambda: paper_perc(paper_ctx), 2)

    print(
        f"# batch={B} (state, lookup, perceiver), image batch={Bi} x 2 cameras, "
        f"threads={args.threads}"
    )
    for name, value in results.items():
        print(f"RESULT {name}={value:.2f}")


if __name__ == "__main__":
    main()
