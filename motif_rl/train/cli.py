"""``motif-rl train tokenizer|predictor|policy|baseline-dp`` and ``motif-rl analyze
tokenizer|predictor``.

Every ``train`` command has the shape of ``train.command`` (options, exit codes, torchrun
relaunch). Imports only argparse at module level; the handlers import torch & co.

One training per run folder: a stage holds ``<out>/.lock`` while it trains, and a second
``train <stage>`` into the same folder is refused at once (exit 1, naming the holder's pid and
host) rather than both writing one folder.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from motif_rl.train.command import add_stage_arguments, run_stage_command


def _out(args, cfg, name: str) -> Path:
    return Path(args.out) if args.out else Path("runs") / cfg.name / name


def _locked(out: Path, stage: str):
    """Hold ``out/.lock`` (rank 0 only: the other torchrun ranks write with it); raises
    ``FolderLocked`` (a RuntimeError: exit 1) when another training holds it."""
    from motif_rl.distributed.launch import is_main_process
    from motif_rl.io import folder_lock, output_folder

    if not is_main_process():
        return contextlib.nullcontext()
    output_folder(out)
    return folder_lock(
        out / ".lock", f"train {stage} into {out}", prefix=f"[train {stage}]", wait=False
    )


def cmd_train_tokenizer(args) -> int:
    def load():
        from motif_rl.config import load_recipe

        return load_recipe(args.recipe, args.overrides)

    def train(cfg):
        from motif_rl.train.tokenizer import train_tokenizer

        out = _out(args, cfg, "tokenizer")
        with _locked(out, "tokenizer"):
            return train_tokenizer(cfg, out, resume=args.resume, progress=not args.no_progress)

    return run_stage_command(args, "tokenizer", load, train)


def cmd_train_predictor(args) -> int:
    def load():
        from motif_rl.config import load_recipe
        from motif_rl.encoders.factory import check_encoder_weights

        cfg = load_recipe(args.recipe, args.overrides)
        check_encoder_weights(cfg.predictor.encoders)  # before --out is created
        return cfg

    def train(cfg):
        from motif_rl.train.predictor import train_predictor

        pcfg = cfg.predictor
        default = Path("runs") / cfg.name / "tokenizer"
        tokenizer = args.tokenizer or pcfg.tokenizer_checkpoint or str(default)
        out = _out(args, cfg, "predictor")
        with _locked(out, "predictor"):
            return train_predictor(
                cfg,
                pcfg,
                out,
                tokenizer_checkpoint=tokenizer,
                resume=args.resume,
                progress=not args.no_progress,
            )

    def note(final: Path) -> str:
        return f" (held-out metrics: {final.parent.parent / 'eval.json'})"

    return run_stage_command(
        args, "predictor", load, train, extra_options=("tokenizer",), done_note=note
    )


def cmd_train_policy(args) -> int:
    def load():
        from motif_rl.config import load_recipe

        return load_recipe(args.recipe, args.overrides)

    def train(cfg):
        from motif_rl.policy.conditioning import load_conditioning
        from motif_rl.train.policy import train_policy

        pcfg = cfg.policy
        out = _out(args, cfg, "policy" if pcfg.motif == "predicted" else f"policy_{pcfg.motif}")
        with _locked(out, "policy"):
            return train_policy(
                cfg,
                pcfg,
                load_conditioning(args.predictor),
                out,
                resume=args.resume,
                progress=not args.no_progress,
            )

    return run_stage_command(args, "policy", load, train, extra_options=("predictor",))


def cmd_train_baseline_dp(args) -> int:
    def load():
        from motif_rl.config import load_recipe_sections

        return load_recipe_sections(args.recipe, args.overrides)

    def train(loaded):
        from motif_rl.train.diffusion_policy import train_diffusion_policy

        cfg, dcfg = loaded
        out = _out(args, cfg, "baseline_dp")
        with _locked(out, "baseline-dp"):
            return train_diffusion_policy(
                cfg, dcfg, out, resume=args.resume, progress=not args.no_progress
            )

    return run_stage_command(args, "baseline-dp", load, train)


def cmd_analyze_tokenizer(args) -> int:
    from motif_rl.checkpoint import CheckpointError
    from motif_rl.tokenizer.analysis import analyze_tokenizer, format_report

    try:
        report = analyze_tokenizer(
            args.checkpoint,
            out_dir=Path(args.out) if args.out else None,
            num_windows=args.windows,
            seed=args.seed,
        )
    except (CheckpointError, RuntimeError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(format_report(report))
    return 0


def cmd_analyze_predictor(args) -> int:
    from motif_rl.checkpoint import CheckpointError
    from motif_rl.predictor.analysis import analyze_predictor, format_analysis

    overrides = list(args.overrides or [])
    if args.dataset:
        overrides.append(f"data.dataset_dir={args.dataset}")
    try:
        report = analyze_predictor(
            args.checkpoint,
            out_dir=Path(args.out) if args.out else None,
            num_windows=args.windows,
            seed=args.seed,
            overrides=overrides,
            progress=not args.no_progress,
        )
    except (CheckpointError, RuntimeError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(format_analysis(report))
    return 0


def _tokenizer_option(parser) -> None:
    parser.add_argument(
        "--tokenizer",
        default=None,
        help="the frozen Stage I checkpoint or run dir (default: predictor.tokenizer_checkpoint, "
        "else runs/<recipe>/tokenizer)",
    )


def _predictor_option(parser) -> None:
    parser.add_argument(
        "--predictor",
        required=True,
        help="the frozen Stage II checkpoint (its tokenizer comes with it)",
    )


def _list_stage_fields(parser, stage: str) -> None:
    """``--help`` ends with the stage's config fields, their defaults and help (built only when
    help is printed: config/show.py ``section_fields``)."""
    plain = parser.format_help

    def format_help() -> str:
        import typing

        from motif_rl.config import DiffusionPolicyConfig, RecipeConfig
        from motif_rl.config.show import section_fields

        section = "baseline_dp" if stage == "baseline-dp" else stage
        cls = (
            DiffusionPolicyConfig
            if section == "baseline_dp"
            else typing.get_type_hints(RecipeConfig)[section]
        )
        return f"{plain()}\n{section_fields(cls, section)}\n"

    parser.format_help = format_help


def register(subparsers) -> None:
    """Add the ``train`` and ``analyze`` command groups."""
    train = subparsers.add_parser("train", help="train one MOTIF stage").add_subparsers(
        dest="train_command", required=True
    )
    stages = (
        ("tokenizer", "Stage I: the action-motif tokenizer (VQ-VAE)", "runs/<recipe>/tokenizer",
         "tokenizer.train.epochs=2", None, cmd_train_tokenizer),
        ("predictor", "Stage II: the multimodal motif predictor (perceiver over frozen encoders)",
         "runs/<recipe>/predictor", "predictor.train.epochs=1 predictor.encoders.language=minilm",
         _tokenizer_option, cmd_train_predictor),
        ("policy", "Stage III: the motif-conditioned flow-matching DiT policy",
         "runs/<recipe>/policy[_<motif>]", "policy.motif=none policy.train.epochs=2",
         _predictor_option, cmd_train_policy),
        ("baseline-dp", "the Diffusion Policy baseline on the same data and split",
         "runs/<recipe>/baseline_dp", "baseline_dp.ddim_steps=8", None, cmd_train_baseline_dp),
    )  # fmt: skip
    for name, help_text, out_default, example, extra, handler in stages:
        p = train.add_parser(name, help=help_text)
        add_stage_arguments(p, out_default, example, extra=extra)
        _list_stage_fields(p, name)
        p.set_defaults(func=handler)

    analyze = subparsers.add_parser("analyze", help="inspect trained models").add_subparsers(
        dest="analyze_command", required=True
    )
    p = analyze.add_parser(
        "tokenizer",
        help="held-out reconstruction, codebook usage, embodiment probe, retrieval, 2-D plot",
    )
    p.add_argument(
        "checkpoint", help="a tokenizer checkpoint dir, or a run dir (its latest checkpoint)"
    )
    p.add_argument(
        "--out", default=None, help="where to write the report (default: <checkpoint>/analysis)"
    )
    p.add_argument("--windows", type=int, default=2048, help="held-out windows to analyse")
    p.add_argument(
        "--seed", type=int, default=0, help="seed of the held-out window draw and the probe"
    )
    p.set_defaults(func=cmd_analyze_tokenizer)

    p = analyze.add_parser(
        "predictor",
        help="held-out Stage II metrics (code accuracy, MSE) per Full/Few group and per robot",
    )
    p.add_argument(
        "checkpoint", help="a predictor checkpoint dir, or a stage/run dir (its latest checkpoint)"
    )
    p.add_argument(
        "--out",
        default=None,
        help="where to write analysis.json (default: <stage dir>/analysis)",
    )
    p.add_argument("--windows", type=int, default=2048, help="held-out windows to evaluate")
    p.add_argument("--seed", type=int, default=0, help="seed of the held-out window draw")
    p.add_argument(
        "--dataset",
        default=None,
        help="the demonstrations dir, when the one recorded in the checkpoint moved "
        "(= data.dataset_dir=DIR)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "overrides",
        nargs="*",
        metavar="key=value",
        help="data.* keys (the held-out source) or predictor.encoders.vision_weights",
    )
    p.set_defaults(func=cmd_analyze_predictor)


def _main(argv=None) -> int:  # python -m motif_rl.train.cli ...
    parser = argparse.ArgumentParser(prog="motif-rl")
    register(parser.add_subparsers(dest="command", required=True))
    from motif_rl.config.overrides import parse_args_with_overrides

    args = parse_args_with_overrides(parser, argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(_main())
