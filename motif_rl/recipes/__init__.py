"""Whole recipes end to end: ``motif-rl run --recipe NAME`` (demos -> I -> II -> III -> eval)."""
