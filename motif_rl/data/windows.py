"""Training windows drawn with TorchRL's ``SliceSampler`` from a
:class:`~motif_rl.data.buffer.DemoDataset`.

One window = L consecutive storage rows of one episode, starting at row t::

    episode rows:   0   1   2  ...  t  t+1 ... t+H_a-1 ... t+H_s-1 ...  T   (T = last row, done)
    Stage I     :              [  pose window: H_s TCP poses, KTC'd -> POSE_WINDOW       ]
    Stage III   :              obs_t, proprio_t
                               [ H_a actions -> ACTION_CHUNK ]
                               [  pose window from t (motif target), H_s steps         ]

    near the end (t + H_s - 1 > T):
                               t ... T | T   T   T  ...     <- padding repeats the last row
    WINDOW_MASK        :       1 ... 1 | 0   0   0  ...
    ACTION_CHUNK_MASK  :       1 ..1 0 | 0   0   0  ...     <- row T has no real action

Padding (TorchRL's ``output_layout="batch_time"``): steps past the episode end repeat the
episode's last row - the last pose (so the canonical window "holds still"), its progress
(1.0) and its action - and are False in WINDOW_MASK. The action at row t is real only
for t < T, so ACTION_CHUNK_MASK = WINDOW_MASK[:H_a] & ~done. Episodes shorter than the
window are one padded window. The sampler picks an episode uniformly, then a start
uniformly inside it (TorchRL's semantics: short episodes are not down-weighted). Stage
II/III never start at the final row (it has no action): such draws are re-drawn.

Pair balancing (``pair_balance`` = a < 1): a draw from episode e of pair p is kept with
probability (n_p^(a-1)) / max (n^(a-1)), so a pair is drawn ~ n_p^a instead of ~ n_p (n_p = the
pair's episodes; a = 0: every pair equally often). Rejection on top of TorchRL's SliceSampler
keeps its slicing and padding exactly (its prioritized variant needs a C++ sum tree that the CPU
wheel lacks: ``SumSegmentTreeFp32 is not available``).

One epoch (``len(sampler)`` batches) = as many windows as there are start rows.

``gripper_channel`` (``tokenizer.model.gripper_channel``): POSE_WINDOW steps get a 10th value,
the gripper state of the row's commanded action (:func:`motif_rl.canonical.gripper_state`);
padded steps repeat the last row's command like its pose.
"""

from __future__ import annotations

import math
from collections import Counter

import torch
from tensordict import TensorDict

from motif_rl import keys
from motif_rl.canonical import KTCTransform
from motif_rl.data.buffer import DemoDataset, dim_mask_tables

MASK_KEY = ("collector", "mask")


def _pair_sizes(dataset: DemoDataset) -> dict[tuple[str, str], int]:
    """Episodes of each (robot, task) pair, in storage order."""
    return dict(Counter((e.robot, e.task) for e in dataset.episodes))


def pair_keep_probability(dataset: DemoDataset, pair_balance: float) -> torch.Tensor | None:
    """(rows,) probability of keeping a window that starts at each storage row, so that pairs
    are drawn ~ n_p^pair_balance; None when nothing is rejected (balance 1 or one pair size)."""
    if not 0.0 <= pair_balance <= 1.0:
        raise ValueError(f"pair_balance must be in [0, 1], got {pair_balance}")
    sizes = _pair_sizes(dataset)
    if pair_balance == 1.0 or len(set(sizes.values())) == 1:
        return None
    weight = {p: n ** (pair_balance - 1.0) for p, n in sizes.items()}
    top = max(weight.values())
    keep = torch.empty(len(dataset))
    for e in dataset.episodes:
        keep[e.start : e.start + e.length] = weight[(e.robot, e.task)] / top
    return keep


def pair_shares(dataset: DemoDataset, pair_balance: float) -> dict[str, float]:
    """Expected share of windows of each "robot/task" pair (episodes drawn uniformly, then kept
    with :func:`pair_keep_probability`)."""
    mass = {p: n**pair_balance for p, n in _pair_sizes(dataset).items()}
    total = sum(mass.values())
    return {f"{robot}/{task}": m / total for (robot, task), m in mass.items()}


class _WindowSampler:
    """Shared machinery: a TensorDictReplayBuffer + SliceSampler over the dataset's storage.

    The buffer's sampler draws (B, L) row indices and the padding mask; this class then
    gathers only the keys its stage needs (why not ``buffer.sample()``: it gathers every
    key at every step, e.g. 32 RGB frames per window where Stage III needs one).
    """

    exclude_final_row = False

    def __init__(
        self,
        dataset: DemoDataset,
        *,
        batch_size: int,
        slice_len: int,
        ktc: bool,
        align_approach_axis: bool,
        replacement: bool,
        seed: int | None,
        pair_balance: float = 1.0,
        gripper_channel: bool = False,
    ):
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        if slice_len < 2:
            raise ValueError(f"window length must be >= 2, got {slice_len}")
        self.dataset, self.batch_size, self.slice_len = dataset, batch_size, slice_len
        self.buffer = dataset.make_buffer(
            slice_len=slice_len, num_slices=batch_size, replacement=replacement, seed=seed
        )
        self.ktc = KTCTransform(
            enabled=ktc, align_approach_axis=align_approach_axis, gripper_channel=gripper_channel
        )
        d = dataset.data
        self._col = {k: d.get(k) for k in d.keys()}  # memmapped columns, looked up once
        self._done = self._col[keys.DONE].reshape(-1)
        self._keep = pair_keep_probability(dataset, pair_balance)  # (rows,) or None
        self.generator: torch.Generator | None = None  # for the keep draws; set by the source

    def _draw(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, L) row indices and (B, L) bool mask of real steps."""
        B, L = self.batch_size, self.slice_len
        if not self.exclude_final_row and self._keep is None:
            idx, info = self.buffer.sampler.sample(self.buffer.storage, B * L)
            return idx[0], info[MASK_KEY]
        # Over-draw and drop windows that start on an episode's final row (Stages II/III) or
        # that pair balancing rejects.
        extra = max(8, B // 4)
        if self._keep is not None:
            extra += math.ceil(B / float(self._keep.mean()))
        idx_parts, mask_parts, have = [], [], 0
        for _ in range(100):
            idx, info = self.buffer.sampler.sample(self.buffer.storage, (B + extra) * L)
            first = idx[0][:, 0]
            good = torch.ones_like(first, dtype=torch.bool)
            if self.exclude_final_row:
                good &= ~self._done[first]
            if self._keep is not None:
                u = torch.rand(first.shape, generator=self.generator)
                good &= u < self._keep[first]
            idx_parts.append(idx[0][good])
            mask_parts.append(info[MASK_KEY][good])
            have += int(good.sum())
            if have >= B:
                return torch.cat(idx_parts)[:B], torch.cat(mask_parts)[:B]
        raise RuntimeError(
            "could not draw windows with a real action: are all episodes a single step?"
        )

    def _pose_window(
        self, idx: torch.Tensor, mask: torch.Tensor, robot_id: torch.Tensor, h: int
    ) -> dict:
        poses = self._col[keys.TCP_POSE][idx[:, :h]]  # (B, H_s, 7)
        actions = self._col[keys.ACTION][idx[:, :h]] if self.ktc.gripper_channel else None
        return {
            keys.POSE_WINDOW: self.ktc.canonicalize(poses, robot_id, actions),  # (B, H_s, 9|10)
            keys.WINDOW_PROGRESS: self._col[keys.PROGRESS][idx[:, :h]],  # (B, H_s)
            keys.WINDOW_MASK: mask[:, :h],  # (B, H_s)
        }

    def _ids(self, first: torch.Tensor) -> dict:
        return {
            k: self._col[k][first]
            for k in (
                keys.ROBOT_ID,
                keys.TASK_ID,
                keys.INSTRUCTION_ID,
                keys.EPISODE_ID,
                keys.PROGRESS,
            )
        }

    @property
    def num_windows(self) -> int:
        """Distinct start rows (windows per epoch)."""
        return len(self.dataset) - (self.dataset.num_episodes if self.exclude_final_row else 0)

    def __len__(self) -> int:
        return math.ceil(self.num_windows / self.batch_size)

    def __iter__(self):
        for _ in range(len(self)):
            yield self.sample()

    def sample(self) -> TensorDict:
        raise NotImplementedError


class StageIWindows(_WindowSampler):
    """Stage I batches: KTC'd TCP windows.

    Yields TensorDict (B,): POSE_WINDOW (B, H_s, 9|10), WINDOW_PROGRESS (B, H_s), WINDOW_MASK
    (B, H_s), ROBOT_ID / TASK_ID / INSTRUCTION_ID / EPISODE_ID (B,), PROGRESS (B,) at the start.

    Args:
        dataset: from :func:`~motif_rl.data.buffer.load_demonstrations`.
        batch_size: B windows per batch.
        window: H_s steps.
        ktc: False = the "w/o KTC" ablation (absolute pose / scale).
        align_approach_axis: see :mod:`motif_rl.canonical`.
        replacement: False = TorchRL's ``SliceSamplerWithoutReplacement`` (each episode once
            per pass over the episodes; the last batch of a pass may be smaller; it has no
            ``span`` option, so windows of episodes longer than the window never cross their end).
        seed: seed of the sampler's own generator (None = torch's global RNG).
        pair_balance: P(pair) ~ n_p^pair_balance (1 = uniform over episodes; see the module doc).
        gripper_channel: append the gripper state to every step (see the module doc).
    """

    def __init__(
        self,
        dataset: DemoDataset,
        batch_size: int = 128,
        *,
        window: int = 32,
        ktc: bool = True,
        align_approach_axis: bool = True,
        replacement: bool = True,
        seed: int | None = None,
        pair_balance: float = 1.0,
        gripper_channel: bool = False,
    ):
        super().__init__(
            dataset,
            batch_size=batch_size,
            slice_len=window,
            ktc=ktc,
            align_approach_axis=align_approach_axis,
            replacement=replacement,
            seed=seed,
            pair_balance=pair_balance,
            gripper_channel=gripper_channel,
        )
        self.window = window

    def sample(self) -> TensorDict:
        idx, mask = self._draw()
        first = idx[:, 0]
        ids = self._ids(first)
        out = {**self._pose_window(idx, mask, ids[keys.ROBOT_ID], self.window), **ids}
        return TensorDict(out, batch_size=[idx.shape[0]])


class StageIIIWindows(_WindowSampler):
    """Stage III (and, with ``include_actions=False``, Stage II) samples at a start row t.

    Yields TensorDict (B,) with
        observation at t: TCP_POSE (B, 7), TASK_STATE (B, E, 7), TASK_STATE_MASK (B, E),
            RGB_BASE / RGB_WRIST (B, H, W, 3) uint8 when the dataset has them;
        PROPRIO (B, P_max) normalised, zero-padded; PROPRIO_DIM_MASK (B, P_max);
        ACTION_CHUNK (B, H_a, A_max) normalised actions t..t+H_a-1, zero-padded dims;
            ACTION_CHUNK_MASK (B, H_a); ACTION_DIM_MASK (B, A_max)   [if include_actions];
        POSE_WINDOW (B, H_s, 9|10), WINDOW_PROGRESS (B, H_s), WINDOW_MASK (B, H_s): the window
            from t;
        ROBOT_ID / TASK_ID / INSTRUCTION_ID / EPISODE_ID (B,), PROGRESS (B,) at t.

    Normalisation uses ``dataset.stats`` (per-robot min/max to [-1, 1]); invert actions with
    ``dataset.stats.action_normalizer().denormalize(chunk, robot_id)``.
    """

    exclude_final_row = True

    def __init__(
        self,
        dataset: DemoDataset,
        batch_size: int = 64,
        *,
        window: int = 32,
        action_horizon: int = 16,
        include_actions: bool = True,
        include_rgb: bool = True,
        ktc: bool = True,
        align_approach_axis: bool = True,
        replacement: bool = True,
        seed: int | None = None,
        pair_balance: float = 1.0,
        gripper_channel: bool = False,
    ):
        if action_horizon < 1:
            raise ValueError(f"action_horizon (H_a) must be >= 1, got {action_horizon}")
        super().__init__(
            dataset,
            batch_size=batch_size,
            slice_len=max(window, action_horizon),
            ktc=ktc,
            align_approach_axis=align_approach_axis,
            replacement=replacement,
            seed=seed,
            pair_balance=pair_balance,
            gripper_channel=gripper_channel,
        )
        self.window, self.action_horizon = window, action_horizon
        self.include_actions, self.include_rgb = include_actions, include_rgb
        self.proprio_dim_mask, self.action_dim_mask = dim_mask_tables()
        self.proprio_norm = dataset.stats.proprio_normalizer()
        self.action_norm = dataset.stats.action_normalizer()

    def sample(self) -> TensorDict:
        idx, mask = self._draw()
        first = idx[:, 0]
        ids = self._ids(first)
        rid = ids[keys.ROBOT_ID]
        out = {
            keys.TCP_POSE: self._col[keys.TCP_POSE][first],
            keys.TASK_STATE: self._col[keys.TASK_STATE][first],
            keys.TASK_STATE_MASK: self._col[keys.TASK_STATE_MASK][first],
            **self._pose_window(idx, mask, rid, self.window),
            **ids,
        }
        if self.include_rgb:
            for k in self.dataset.rgb_keys:
                out[k] = self._col[k][first]
        if self.include_actions:
            p_mask, a_mask = self.proprio_dim_mask[rid], self.action_dim_mask[rid]
            out[keys.PROPRIO] = (
                self.proprio_norm.normalize(self._col[keys.PROPRIO][first], rid) * p_mask
            )
            out[keys.PROPRIO_DIM_MASK] = p_mask
            h = idx[:, : self.action_horizon]
            chunk = self.action_norm.normalize(self._col[keys.ACTION][h], rid)  # (B, H_a, A_max)
            out[keys.ACTION_CHUNK] = chunk * a_mask[:, None, :]
            out[keys.ACTION_CHUNK_MASK] = mask[:, : self.action_horizon] & ~self._done[h]
            out[keys.ACTION_DIM_MASK] = a_mask
        return TensorDict(out, batch_size=[idx.shape[0]])


class StageIIWindows(StageIIIWindows):
    """Stage II samples: observation at t + the pose window from t (no proprio/actions)."""

    def __init__(self, dataset: DemoDataset, batch_size: int = 128, **kwargs):
        kwargs.setdefault("include_actions", False)
        super().__init__(dataset, batch_size, **kwargs)
