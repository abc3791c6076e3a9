"""Start the same command twice at once (two real processes on one folder) and collect both."""

import subprocess


def run_twice(argv: list[str], cwd=None, timeout: float = 120) -> tuple[list[int], list[str]]:
    """(return codes, combined stdout+stderr logs) of two concurrent runs of ``argv``."""
    procs = [
        subprocess.Popen(argv, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for _ in range(2)
    ]
    logs = [p.communicate(timeout=timeout)[0] for p in procs]
    return [p.returncode for p in procs], logs
