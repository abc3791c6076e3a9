"""Length arithmetic of the tokenizer's temporal conv stack (no torch import: configs use it)."""

from __future__ import annotations


def conv_output_length(length: int, kernels: list[int], strides: list[int]) -> int:
    """Steps left after Conv1d layers with 'same' padding ``k // 2``: H_s -> M.

    Each layer maps ``L -> floor((L + 2 (k // 2) - k) / s) + 1``; e.g. 32 -> 16 -> 16 for
    kernels [5, 3], strides [2, 1].
    """
    for k, s in zip(kernels, strides):
        length = (length + 2 * (k // 2) - k) // s + 1
    return length
