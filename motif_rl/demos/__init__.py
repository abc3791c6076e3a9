"""Expert demonstrations: recording (``record``), resumable multi-process generation
(``generate``), ``inspect``, and RGB replay (``render``). The file format and its checks are
:mod:`motif_rl.data.trajectory_file`. Kept import-free so ``motif-rl --help`` stays fast.
"""
