"""Does LeRobot itself load what ``motif-rl data export-lerobot`` writes? (not part of make test)

Writes a small synthetic dataset (panda, PushCube + PullCube, with base-camera RGB), exports it,
and loads the export with ``lerobot``'s own ``LeRobotDataset`` in a separate throw-away venv
(lerobot pins an older torch than motif-rl, so it is never installed in .venv). By default the
venv gets ``pip install lerobot==VERSION`` with lerobot's own pinned torch (a large download);
``--reuse-torch`` instead reuses .venv's packages through a ``.pth`` file and adds lerobot with
``--no-deps`` plus the few packages its dataset code imports (works only where a torchvision
built for .venv's torch can be installed)::

    .venv/bin/python bench/lerobot_compat.py [--venv /tmp/motif-lerobot-compat] [--lerobot 0.4.4]

It checks: frame and episode counts, per-frame ``action`` / ``observation.state`` against the
parquet values motif-rl wrote, the task string, and one decoded video frame against the source
image (h264 is lossy). Ends with RESULT lines (``lerobot_load_ok=1`` when everything matched).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import sysconfig
import tempfile
import textwrap
from pathlib import Path

# What LeRobotDataset's import chain needs beyond .venv (lerobot itself goes in with --no-deps).
EXTRA = [
    "datasets>=4.0,<5",
    "pandas",
    "huggingface-hub>=0.34.2,<0.36",
    "av>=15,<16",
    "draccus==0.10.0",
    "jsonlines",
    "deepdiff",
    "termcolor",
    "einops",
]
TORCHVISION = "torchvision==0.28.0"  # the one built for .venv's torch 2.13 (installed --no-deps)

CHILD = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    import pyarrow.parquet as pq
    import lerobot
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = sys.argv[1]
    ds = LeRobotDataset("motif-rl/panda", root=root, video_backend="pyav")
    data = pq.read_table(root + "/data/chunk-000/file-000.parquet")
    act = np.asarray(data.column("action").to_pylist(), dtype=np.float32)
    state = np.asarray(data.column("observation.state").to_pylist(), dtype=np.float32)
    idx = [0, len(ds) // 2, len(ds) - 1]
    items = [ds[i] for i in idx]
    out = {
        "lerobot_version": getattr(lerobot, "__version__", "?"),
        "frames": len(ds),
        "episodes": ds.meta.total_episodes,
        "fps": ds.fps,
        "action_diff": max(float(np.abs(it["action"].numpy() - act[i]).max())
                           for i, it in zip(idx, items)),
        "state_diff": max(float(np.abs(it["observation.state"].numpy() - state[i]).max())
                          for i, it in zip(idx, items)),
        "task": items[0]["task"],
        "image_shape": list(items[0]["observation.images.base_camera"].shape),
        "image0": (items[0]["observation.images.base_camera"].numpy() * 255).round().tolist(),
    }
    print("CHILD " + json.dumps(out))
    """
)


def _run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    print("$", " ".join(cmd), flush=True)
    return subprocess.run(cmd, check=True, text=True, **kw)


def make_venv(venv: Path, lerobot: str, reuse_torch: bool) -> Path:
    py = venv / "bin" / "python"
    if not py.exists() and not reuse_torch:
        _run([sys.executable, "-m", "venv", str(venv)])
        _run([str(py), "-m", "pip", "install", "-q", f"lerobot=={lerobot}"])
    elif not py.exists():
        _run([sys.executable, "-m", "venv", str(venv)])
        code = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
        site = Path(subprocess.check_output([str(py), "-c", code], text=True).strip())
        (site / "_motif_rl_venv.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
        pip = [str(py), "-m", "pip", "install", "-q"]
        _run([*pip, "--no-deps", f"lerobot=={lerobot}", TORCHVISION])
        _run([*pip, *EXTRA])
    return py


def smooth_dataset(root: Path) -> Path:
    import h5py
    import numpy as np

    from motif_rl.data.synthetic import write_synthetic_dataset

    write_synthetic_dataset(root, robots=["panda"], tasks=["PushCube", "PullCube"],
                            episodes_per_pair=3, min_steps=20, max_steps=30, rgb=True)  # fmt: skip
    for path in root.glob("panda/*.h5"):
        with h5py.File(path, "r+") as f:
            for name in f:
                ds = f[f"{name}/obs/sensor_data/base_camera/rgb"]
                y, x = np.mgrid[0:16, 0:16]
                frames = [np.stack([x * 12 + t * 3, y * 12, np.full_like(x, 100)], -1)
                          for t in range(ds.shape[0])]  # fmt: skip
                ds[...] = np.clip(np.stack(frames), 0, 255).astype(np.uint8)
    return root


def main() -> int:
    import numpy as np

    from motif_rl.lerobot.export import export_lerobot

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--venv", default=str(Path(tempfile.gettempdir()) / "motif-lerobot-compat"))
    ap.add_argument("--lerobot", default="0.4.4", help="lerobot version to check against")
    ap.add_argument("--reuse-torch", action="store_true", help="reuse .venv's torch (see above)")
    args = ap.parse_args()

    work = Path(tempfile.mkdtemp(prefix="lerobot-compat-"))
    src = smooth_dataset(work / "syn")
    export_lerobot(src, work / "lr")
    py = make_venv(Path(args.venv), args.lerobot, args.reuse_torch)
    proc = subprocess.run([str(py), "-c", CHILD, str(work / "lr" / "panda")],
                          capture_output=True, text=True)  # fmt: skip
    line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("CHILD ")), None)
    if proc.returncode != 0 or line is None:
        print(proc.stdout[-4000:], proc.stderr[-4000:], sep="\n")
        print("RESULT lerobot_load_ok=0")
        return 1
    got = json.loads(line[6:])
    info = json.loads((work / "lr/panda/meta/info.json").read_text())
    import h5py

    with h5py.File(src / "panda/PullCube.h5", "r") as f:  # frame 0 = PullCube episode 0 (sorted)
        first = f["traj_0/obs/sensor_data/base_camera/rgb"][0].astype(np.float64)
    image = np.asarray(got.pop("image0")).transpose(1, 2, 0)  # LeRobot gives (C, H, W) in [0, 1]
    video_err = float(np.abs(image - first).mean())
    ok = (
        got["frames"] == info["total_frames"]
        and got["episodes"] == info["total_episodes"]
        and got["action_diff"] == 0.0
        and got["state_diff"] == 0.0
        and got["task"] == "pull the cube to the goal region"
        and video_err < 4.0
    )
    print(json.dumps(got, indent=1))
    print(f"checked against lerobot {got['lerobot_version']} ({args.venv})")
    print(f"RESULT lerobot_load_ok={int(ok)}")
    print(f"RESULT frames_loaded={got['frames']}")
    print(f"RESULT action_max_abs_diff={got['action_diff']}")
    print(f"RESULT video_frame_mean_abs_err={video_err:.3f}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
