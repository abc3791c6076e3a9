"""A clear message when SAPIEN finds no Vulkan device, instead of its bare traceback."""

from __future__ import annotations


class RenderDeviceError(RuntimeError):
    """SAPIEN could not find a Vulkan device to render with."""


_VULKAN_HINTS = ("supported physical device", "vulkan", "vk::", "failed to create")


def is_vulkan_error(err: BaseException) -> bool:
    text = str(err).lower()
    return any(h in text for h in _VULKAN_HINTS)


def vulkan_error(err: BaseException) -> RenderDeviceError:
    return RenderDeviceError(
        f"SAPIEN found no usable Vulkan device ({err}). Without a GPU driver SAPIEN renders on "
        "the CPU through Mesa's lavapipe, which must be Mesa >= 24.3 (Debian 12's own 22.3 is "
        "too old). Fix: run `make setup` as root (it installs mesa-vulkan-drivers from "
        "bookworm-backports on Debian 12), or install a GPU Vulkan driver."
    )
