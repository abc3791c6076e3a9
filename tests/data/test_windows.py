"""Stage I / II / III windows: shapes, episode boundaries (pad + mask), short episodes, KTC,
chunks."""

import pytest
import torch

from motif_rl import keys
from motif_rl.canonical import canonicalize_window, embodiment_tables
from motif_rl.data.buffer import load_demonstrations, padded_dims
from motif_rl.data.synthetic import write_synthetic_dataset
from motif_rl.data.windows import StageIIIWindows, StageIIWindows, StageIWindows

IDENTITY9 = torch.tensor([0.0, 0, 0, 1, 0, 0, 0, 1, 0])


@pytest.fixture(scope="module")
def ds(syn_dir, tmp_path_factory):
    return load_demonstrations(syn_dir, cache_root=tmp_path_factory.mktemp("cache"), progress=False)


@pytest.fixture(scope="module")
def short_ds(tmp_path_factory):
    """Episodes of 3..6 steps: all shorter than the 32-step window."""
    d = write_synthetic_dataset(
        tmp_path_factory.mktemp("short"),
        robots=["panda", "widowxai"],
        tasks=["PushCube"],
        episodes_per_pair=3,
        min_steps=3,
        max_steps=6,
    )
    return load_demonstrations(d, cache_root=tmp_path_factory.mktemp("cache"), progress=False)


def _episode_of(ds, episode_id):
    return ds.episodes[int(episode_id)]


def test_stage1_shapes_and_first_pose_identity(ds):
    b = StageIWindows(ds, batch_size=64, seed=0).sample()
    assert b.batch_size == (64,)
    assert b[keys.POSE_WINDOW].shape == (64, 32, 9)
    assert b[keys.WINDOW_PROGRESS].shape == (64, 32) and b[keys.WINDOW_MASK].dtype == torch.bool
    assert torch.allclose(b[keys.POSE_WINDOW][:, 0], IDENTITY9.expand(64, 9), atol=1e-5)
    for k in (keys.ROBOT_ID, keys.TASK_ID, keys.INSTRUCTION_ID, keys.EPISODE_ID, keys.PROGRESS):
        assert b[k].shape == (64,)


def test_windows_stay_in_one_episode_and_match_storage(ds):
    """Recompute every window from the storage rows of its episode and compare."""
    sampler = StageIWindows(ds, batch_size=128, seed=1)
    b = sampler.sample()
    scales, align = embodiment_tables()
    n_padded = 0
    for i in range(128):
        rec = _episode_of(ds, b[keys.EPISODE_ID][i])
        prog = ds.data[keys.PROGRESS][rec.start : rec.start + rec.length]
        t = int(torch.isclose(prog, b[keys.PROGRESS][i]).nonzero()[0])
        real = min(32, rec.length - t)
        mask = b[keys.WINDOW_MASK][i]
        assert mask[:real].all() and not mask[real:].any()
        rows = torch.arange(32).clamp_max(real - 1) + rec.start + t  # padding repeats the last row
        raw = ds.data[keys.TCP_POSE][rows]
        rid = b[keys.ROBOT_ID][i]
        expect = canonicalize_window(raw[None], scales[rid][None], alignment=align[rid][None])[0]
        assert torch.allclose(b[keys.POSE_WINDOW][i], expect, atol=1e-5)
        assert torch.allclose(b[keys.WINDOW_PROGRESS][i], ds.data[keys.PROGRESS][rows])
        n_padded += int(real < 32)
    assert n_padded > 0  # episodes are 10..40 steps: many windows cross the end


def test_padding_repeats_the_last_pose(ds):
    b = StageIWindows(ds, batch_size=256, seed=2).sample()
    m = b[keys.WINDOW_MASK]
    rows = (~m).any(-1).nonzero().squeeze(-1)
    assert len(rows)
    for i in rows.tolist():
        last = int(m[i].sum()) - 1
        assert (b[keys.POSE_WINDOW][i, last + 1 :] == b[keys.POSE_WINDOW][i, last]).all()
        assert (
            b[keys.WINDOW_PROGRESS][i, last] == 1.0
        )  # padding starts after the episode's final row


def test_short_episodes_give_one_padded_window(short_ds):
    b = StageIWindows(short_ds, batch_size=32, seed=3).sample()
    lengths = b[keys.WINDOW_MASK].sum(-1)
    assert (lengths >= 1).all() and (lengths <= 7).all()
    b3 = StageIIIWindows(short_ds, batch_size=32, seed=3).sample()
    assert b3[keys.ACTION_CHUNK_MASK][:, 0].all()  # every Stage III sample has a real first action
    assert (b3[keys.ACTION_CHUNK_MASK].sum(-1) <= 6).all()


def test_stage3_sample(ds):
    sampler = StageIIIWindows(ds, batch_size=128, seed=4)
    b = sampler.sample()
    p_max, a_max = padded_dims()
    assert b[keys.ACTION_CHUNK].shape == (128, 16, a_max)
    assert b[keys.PROPRIO].shape == (128, p_max) and b[keys.PROPRIO_DIM_MASK].shape == (128, p_max)
    assert b[keys.POSE_WINDOW].shape == (128, 32, 9) and b[keys.TASK_STATE].shape == (128, 3, 7)
    assert (b[keys.ACTION_CHUNK].abs() <= 1 + 1e-5).all()  # min/max-normalised
    assert (
        b[keys.ACTION_CHUNK][~b[keys.ACTION_DIM_MASK][:, None, :].expand(-1, 16, -1)] == 0
    ).all()
    assert (b[keys.PROPRIO][~b[keys.PROPRIO_DIM_MASK]] == 0).all()
    # The chunk mask stops before the final row (it has no action); the window mask includes it.
    for i in range(128):
        rec = _episode_of(ds, b[keys.EPISODE_ID][i])
        prog = ds.data[keys.PROGRESS][rec.start : rec.start + rec.length]
        t = int(torch.isclose(prog, b[keys.PROGRESS][i]).nonzero()[0])
        T = rec.length - 1
        assert t < T
        assert int(b[keys.ACTION_CHUNK_MASK][i].sum()) == min(16, T - t)
        assert int(b[keys.WINDOW_MASK][i].sum()) == min(32, T + 1 - t)
        rid = b[keys.ROBOT_ID][i : i + 1]
        raw = sampler.action_norm.denormalize(b[keys.ACTION_CHUNK][i : i + 1], rid)[0]
        n = min(16, T - t)
        assert torch.allclose(
            raw[:n],
            ds.data[keys.ACTION][rec.start + t : rec.start + t + n] * b[keys.ACTION_DIM_MASK][i],
            atol=1e-4,
        )


def test_stage2_has_no_actions(ds):
    b = StageIIWindows(ds, batch_size=8, seed=5).sample()
    assert (
        keys.ACTION_CHUNK not in b.keys()
        and keys.POSE_WINDOW in b.keys()
        and keys.TASK_STATE in b.keys()
    )


def test_seed_reproducible_and_epoch_length(ds):
    a = StageIWindows(ds, batch_size=16, seed=7).sample()
    b = StageIWindows(ds, batch_size=16, seed=7).sample()
    assert (a == b).all()
    s = StageIWindows(ds, batch_size=100)
    assert len(s) == -(-len(ds) // 100) and sum(1 for _ in s) == len(s)


def test_without_replacement_covers_each_episode_once(ds):
    s = StageIWindows(ds, batch_size=ds.num_episodes, replacement=False, seed=0)
    ids = s.sample()[keys.EPISODE_ID]
    assert sorted(ids.tolist()) == list(range(ds.num_episodes))


def test_ktc_off_gives_absolute_poses(ds):
    b = StageIWindows(ds, batch_size=32, ktc=False, seed=8).sample()
    assert not torch.allclose(b[keys.POSE_WINDOW][:, 0], IDENTITY9.expand(32, 9), atol=1e-3)


def test_synthetic_tasks_align_across_robots(tmp_path):
    """The synthetic generator makes the same task the same canonical motion on every robot."""
    d = write_synthetic_dataset(
        tmp_path / "d", tasks=["PushCube"], episodes_per_pair=2, min_steps=31, max_steps=31
    )
    ds = load_demonstrations(d, cache_root=tmp_path / "c", progress=False)
    scales, align = embodiment_tables()
    wins = []
    for rec in ds.episodes[::2]:  # episode 0 of each robot, the whole 32-row episode
        raw = ds.data[keys.TCP_POSE][rec.start : rec.start + 32]
        rid = ds.data[keys.ROBOT_ID][rec.start]
        wins.append(
            canonicalize_window(raw[None], scales[rid][None], alignment=align[rid][None])[0]
        )
    for w in wins[1:]:
        assert (w - wins[0]).abs().max() < 0.1  # same template up to the random yaw/scale jitter


@pytest.fixture(scope="module")
def unbalanced_ds(syn_dir, tmp_path_factory):
    """panda/PushCube keeps 1 episode (a Few pair, K = 1); the other 5 pairs keep 6 each."""
    from motif_rl.data.split import SplitSpec

    allocation = {r: {"PushCube": "full", "PickCube": "full"} for r in ("panda", "xarm6")}
    allocation["panda"]["PushCube"] = "few"
    allocation["widowxai"] = {"PushCube": "full", "PickCube": "full"}
    spec = SplitSpec(allocation=allocation, shots=1, full_demos=6)
    return load_demonstrations(
        syn_dir, spec, cache_root=tmp_path_factory.mktemp("cache"), progress=False
    )


def _measured_shares(ds, sampler_cls, balance, draws=60):
    s = sampler_cls(ds, batch_size=256, seed=0, pair_balance=balance)
    s.generator = torch.Generator().manual_seed(1)
    counts: dict[str, int] = {}
    for _ in range(draws):
        for eid in s.sample().get(keys.EPISODE_ID).tolist():
            e = ds.episodes[int(eid)]
            counts[f"{e.robot}/{e.task}"] = counts.get(f"{e.robot}/{e.task}", 0) + 1
    total = sum(counts.values())
    return {p: c / total for p, c in counts.items()}


@pytest.mark.parametrize("sampler_cls", [StageIWindows, StageIIIWindows])
@pytest.mark.parametrize("balance", [1.0, 0.5, 0.0])
def test_pair_balance_draws_pairs_as_promised(unbalanced_ds, sampler_cls, balance):
    from motif_rl.data.windows import pair_shares

    want = pair_shares(unbalanced_ds, balance)
    got = _measured_shares(unbalanced_ds, sampler_cls, balance)
    assert set(got) == set(want)
    for pair, share in want.items():
        assert abs(got[pair] - share) < 0.02, (pair, got[pair], share)
    few = want["panda/PushCube"]
    # 1 episode among 1 + 5 x 6 = 31: 3.2 % at 1, 1 / 6 = 16.7 % at 0, sqrt-tempered between
    expected_few = {1.0: 1 / 31, 0.5: 1 / (1 + 5 * 6**0.5), 0.0: 1 / 6}[balance]
    assert few == pytest.approx(expected_few)


def test_pair_balance_one_is_the_unbalanced_sampler_bit_for_bit(unbalanced_ds):
    a = StageIIIWindows(unbalanced_ds, batch_size=32, seed=3).sample()
    b = StageIIIWindows(unbalanced_ds, batch_size=32, seed=3, pair_balance=1.0).sample()
    assert torch.equal(a.get(keys.ACTION_CHUNK), b.get(keys.ACTION_CHUNK))
    assert torch.equal(a.get(keys.EPISODE_ID), b.get(keys.EPISODE_ID))


def test_pair_balance_keeps_windows_inside_their_episode(unbalanced_ds):
    b = StageIIIWindows(unbalanced_ds, batch_size=128, seed=0, pair_balance=0.0).sample()
    assert b.batch_size == torch.Size([128])
    progress = b.get(keys.PROGRESS)
    assert ((progress >= 0) & (progress < 1)).all()  # never the final row (1.0): it has no action
    assert b.get(keys.ACTION_CHUNK_MASK)[:, 0].all()  # so every window has a first real action
    with pytest.raises(ValueError, match="pair_balance must be in"):
        StageIWindows(unbalanced_ds, batch_size=8, pair_balance=1.5)


def test_train_config_rejects_a_balance_outside_0_1():
    from motif_rl.config.train import TrainConfig

    with pytest.raises(ValueError, match="pair_balance"):
        TrainConfig(pair_balance=-0.1)


def test_validation_windows_use_the_training_splits_normalisation(syn_dir, tmp_path, monkeypatch):
    from motif_rl.config import DataConfig
    from motif_rl.data.sources import make_sources

    monkeypatch.setenv("MOTIF_CACHE_DIR", str(tmp_path / "cache"))
    table = {r: {"PushCube": "full", "PickCube": "few"} for r in ("panda", "xarm6", "widowxai")}
    data = DataConfig(
        source="demos", dataset_dir=str(syn_dir), allocation=table, shots=2, val_fraction=0.3
    )
    train, val = make_sources(data, "policy", progress=False)
    assert train.dataset is not val.dataset
    assert val.dataset.stats.to_json() == train.dataset.stats.to_json()
    # and the validation windows are cut with them: the same chunk normalises alike
    gen = torch.Generator().manual_seed(0)
    batch = val.sample(4, gen)
    assert batch.get(keys.ACTION_CHUNK).abs().max() <= 1.5  # inside the training range, padded
