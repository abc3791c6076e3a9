"""Expert demonstrations: recording (``record``), resumable multi-process generation
(``generate``), the file format and its checks (``format``), ``inspect``, and RGB replay
(``render``). Kept import-free so ``motif-rl --help`` stays fast.
"""
