"""Demonstrations: trajectory files -> TorchRL replay buffers -> training windows.

See docs/data.md for the key contract, the window diagram, the split and KTC.
"""
