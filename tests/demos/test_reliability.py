"""Nothing lost, nothing silently wrong (issue 22) for demo datasets, without a simulator:
concurrent generations, what ``inspect`` checks, orphan workers, bad ``--out`` and a full disk."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from motif_rl.cli import main
from motif_rl.data.trajectory_file import DataFormatError, pair_paths, read_json, write_json
from motif_rl.demos.inspect import inspect_dataset
from tests.concurrency import run_twice
from tests.demos.sealed import write_sealed_pair

REPO = Path(__file__).resolve().parents[2]
PUSH = ("panda", "PushCube")


@pytest.fixture()
def pair(tmp_path):
    """A sealed panda/PushCube pair of 12 demos (seeds 0..11) in tmp_path/d."""
    root = tmp_path / "d"
    write_sealed_pair(root, *PUSH, list(range(12)))
    return root


def _problems(root) -> str:
    summaries, problems = inspect_dataset(root)
    return "\n".join(problems)


def test_a_sealed_pair_passes_inspect(pair):
    summaries, problems = inspect_dataset(pair)
    assert problems == [] and summaries[0].episodes == 12
    with h5py.File(pair_paths(pair, *PUSH)[0]) as f:
        assert f["traj_0/actions"].fletcher32 and f["traj_0/obs/agent/qvel"].fletcher32


def test_two_generations_into_one_folder_wait_instead_of_duplicating(tmp_path):
    out = tmp_path / "D"
    code = f"from tests.demos.sealed import main; main({str(out)!r}, 12)"
    codes, logs = run_twice([sys.executable, "-c", code], cwd=REPO)
    assert codes == [0, 0], logs
    seeds = [e["episode_seed"] for e in read_json(pair_paths(out, *PUSH)[1])["episodes"]]
    assert seeds == list(range(12))  # not 24 with 0..9 twice
    assert any("[demos] waiting for demo generation" in log for log in logs), logs
    assert _problems(out) == ""


def test_duplicated_seeds_fail_inspect(pair):
    _, json_path = pair_paths(pair, *PUSH)
    write_sealed_pair(pair, *PUSH, list(range(10)) + list(range(10)), requested=12)
    assert "both have seed 0" in _problems(pair)
    assert json_path.exists()


@pytest.mark.parametrize(
    "dataset", ["actions", "obs/agent/qpos", "obs/agent/qvel", "obs/extra/motif_tcp_pose",
                "obs/extra/motif_task_state"],
)  # fmt: skip
def test_nan_in_any_array_training_reads_fails_inspect(pair, dataset):
    _poke(pair, dataset, np.nan)
    assert "NaN/inf" in _problems(pair)


@pytest.mark.parametrize(
    ("dataset", "value", "words"),
    [
        ("actions", 1e30, "'actions' holds 1e+30"),
        ("obs/extra/motif_tcp_pose", 1e6, "'tcp_pose' holds 1e+06"),
        ("obs/agent/qvel", 1e5, "'qvel' holds 1e+05"),
        ("obs/extra/motif_task_state", -50.0, "'task_state' holds -50"),
    ],
)
def test_finite_garbage_fails_inspect_and_the_loader(pair, dataset, value, words, tmp_path):
    from motif_rl.data.buffer import load_demonstrations

    _poke(pair, dataset, value)
    assert words in _problems(pair)
    with pytest.raises(DataFormatError, match=words.replace("+", r"\+")):
        load_demonstrations(pair, cache_root=tmp_path / "cache", progress=False)


def _poke(root, dataset, value, reseal=True):
    """Write ``value`` into traj_3/<dataset> (the file stays consistent: resealed)."""
    from motif_rl.data.trajectory_file import seal

    h5_path, json_path = pair_paths(root, *PUSH)
    with h5py.File(h5_path, "r+") as f:
        d = f[f"traj_3/{dataset}"]
        arr = d[()]
        arr.reshape(-1)[1] = value
        d[...] = arr
    if reseal:
        write_json(json_path, seal(read_json(json_path), h5_path))


@pytest.mark.parametrize("percent", [5, 15, 30, 70, 85, 95])
def test_random_bytes_anywhere_in_the_h5_fail_inspect_and_the_loader(pair, percent, tmp_path):
    from motif_rl.data.buffer import load_demonstrations

    h5_path = pair_paths(pair, *PUSH)[0]
    data = bytearray(h5_path.read_bytes())
    at = len(data) * percent // 100
    data[at : at + 64] = np.random.default_rng(percent).bytes(64)
    h5_path.write_bytes(bytes(data))
    assert _problems(pair) != ""
    with pytest.raises(DataFormatError):
        load_demonstrations(pair, cache_root=tmp_path / "cache", progress=False)


def test_damaged_chunks_are_caught_by_fletcher32_without_the_seal(pair):
    """Even with the json's sha256 removed, h5py's checksum refuses a damaged dataset."""
    h5_path, json_path = pair_paths(pair, *PUSH)
    meta = read_json(json_path)
    del meta["motif"]["h5_sha256"]
    write_json(json_path, meta)
    with h5py.File(h5_path) as f:
        offset = f["traj_5/actions"].id.get_chunk_info(0).byte_offset
    data = bytearray(h5_path.read_bytes())
    data[offset + 8] ^= 0xFF
    h5_path.write_bytes(bytes(data))
    assert "unreadable" in _problems(pair) or "cannot read" in _problems(pair)


def test_a_short_pair_without_a_manifest_is_partial(tmp_path):
    root = tmp_path / "d"
    write_sealed_pair(root, *PUSH, list(range(10)), requested=12)  # killed at 10 of 12
    assert not (root / "manifest.json").exists()
    assert "partial, 10/12 episodes" in _problems(root)


def test_h5_holding_episodes_the_json_does_not_list_is_an_error(pair, tmp_path):
    from motif_rl.data.buffer import load_demonstrations

    _, json_path = pair_paths(pair, *PUSH)
    meta = read_json(json_path)
    meta["episodes"] = meta["episodes"][:8]
    write_json(json_path, meta)
    assert "json/h5 mismatch" in _problems(pair)
    with pytest.raises(DataFormatError, match="lists 8"):
        load_demonstrations(pair, cache_root=tmp_path / "cache", progress=False)


def test_a_scratch_folder_is_not_a_pair(pair):
    scratch = pair / ".scratch-panda-PushCube-abc"
    scratch.mkdir()
    (scratch / "episodes.json").write_text("{}")
    (scratch / "episodes.h5").write_bytes(b"")
    summaries, problems = inspect_dataset(pair)
    assert problems == [] and [s.robot for s in summaries] == ["panda"]
    from motif_rl.data.trajectory_file import find_pair_files

    assert [p.parent.name for p in find_pair_files(pair)] == ["panda"]


def test_generate_into_an_existing_file_is_a_clear_error(tmp_path, capsys):
    out = tmp_path / "afile"
    out.write_text("x")
    code = main(["demos", "generate", "--robots", "panda", "--tasks", "PushCube", "--num", "1",
                 "--out", str(out)])  # fmt: skip
    assert code == 2
    assert "is an existing file, not a folder" in capsys.readouterr().err


def test_a_full_disk_is_a_clear_error_and_leaves_no_scratch(tmp_path, monkeypatch, capsys):
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**9, 10**9 - 2**20, 2**20))
    out = tmp_path / "D"
    code = main(["demos", "generate", "--robots", "panda", "--tasks", "PushCube", "--num", "1",
                 "--out", str(out)])  # fmt: skip
    assert code == 1
    assert "MB free on the disk of" in capsys.readouterr().err
    assert not list(out.glob(".scratch-*"))


def test_workers_die_with_their_parent(tmp_path):
    """kill -9 of the parent: its pool workers (initialised as generate's are) exit too."""
    script = textwrap.dedent(
        """
        import multiprocessing as mp, os, sys, time
        from concurrent.futures import ProcessPoolExecutor
        from motif_rl.demos.generate import _init_worker

        if __name__ == "__main__":
            ctx = mp.get_context("spawn")
            pool = ProcessPoolExecutor(1, mp_context=ctx, initializer=_init_worker,
                                       initargs=(ctx.Queue(), os.getpid()))
            print(pool.submit(os.getpid).result(), flush=True)
            pool.submit(time.sleep, 120)
            time.sleep(120)
        """
    )
    path = tmp_path / "parent.py"
    path.write_text(script)
    parent = subprocess.Popen(
        [sys.executable, str(path)], cwd=REPO, stdout=subprocess.PIPE, text=True
    )
    worker = int(parent.stdout.readline())
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and _alive(worker):
        time.sleep(0.2)
    assert not _alive(worker), "the worker outlived its killed parent"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (reparented, not yet reaped) counts as gone
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False
