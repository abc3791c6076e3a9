"""Stage III windows plus an observation history: the Diffusion Policy baseline's samples.

A window at row t (the Stage III sample, unchanged) gains, under the nested key ``"dp"``, the
To observations t-To+1 .. t and the H actions t-To+1 .. t+H-To (``haosulab/ManiSkill``
``examples/baselines/diffusion_policy/train.py``, ``SmallDemoDataset_DiffusionPolicy``)::

    rows        t-1   t    t+1  ...  t+14          (To = 2, H = 16)
    obs          o     o                            "dp" obs keys (B, To, ...)
    actions      p     a    a   ...   a             "dp" ACTION_CHUNK (B, H, A_max); the policy
                                                    executes a_t .. a_{t+7} (index To-1 on)

Near the episode start the history repeats the first row (obs and action), as the reference
pads before the trajectory; past the episode end the chunk repeats the last action (the Stage
III padding: absolute joint targets held still, the reference's "stay still" padding), so all H
steps are training targets. Keys under ``"dp"``: PROPRIO (B, To, P_max) normalised + padded,
TCP_POSE (B, To, 7), TASK_STATE (B, To, E, 7), TASK_STATE_MASK (B, To, E), ACTION_CHUNK
(B, H, A_max) normalised.

The windows are drawn exactly as :class:`StageIIIWindows` draws them (same RNG use), so a
history source and a Stage III source given the same generator yield the same windows.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase

from motif_rl import keys
from motif_rl.config import DataConfig
from motif_rl.data.buffer import DemoDataset
from motif_rl.data.normalization import NormalizationStats
from motif_rl.data.windows import StageIIIWindows

HISTORY = "dp"  # the nested key of the history entries
OBS_KEYS = (keys.PROPRIO, keys.TCP_POSE, keys.TASK_STATE, keys.TASK_STATE_MASK)


def history_rows(t: torch.Tensor, episode_of_row: torch.Tensor, obs_horizon: int) -> torch.Tensor:
    """(B, To) storage rows t-To+1 .. t (oldest first), clamped at each episode's first row."""
    rows, prev = [t], t
    for _ in range(obs_horizon - 1):
        cand = (prev - 1).clamp(min=0)
        same = (cand < prev) & (episode_of_row[cand] == episode_of_row[t])
        prev = torch.where(same, cand, prev)
        rows.append(prev)
    return torch.stack(rows[::-1], dim=1)


class HistoryWindows(StageIIIWindows):
    """:class:`StageIIIWindows` + the ``"dp"`` history entries (module docstring).

    stats: normalise proprio and actions with these (the training split's) instead of the
    dataset's own (a validation split has its own min/max); None keeps the dataset's.
    """

    def __init__(
        self,
        dataset: DemoDataset,
        batch_size: int = 64,
        *,
        obs_horizon: int = 2,
        pred_horizon: int = 16,
        stats: NormalizationStats | None = None,
        **kwargs,
    ):
        super().__init__(dataset, batch_size, **kwargs)
        if obs_horizon < 1 or pred_horizon < obs_horizon:
            raise ValueError(
                f"need 1 <= obs_horizon <= pred_horizon, got {obs_horizon}, {pred_horizon}"
            )
        future = pred_horizon - obs_horizon + 1
        if self.action_horizon < future:
            raise ValueError(
                f"a prediction horizon of {pred_horizon} with {obs_horizon} observations needs "
                f"{future} actions from t on, but data.action_horizon is {self.action_horizon}: "
                f"set data.action_horizon >= {future} or lower baseline_dp.pred_horizon"
            )
        self.obs_horizon, self.pred_horizon = obs_horizon, pred_horizon
        if stats is not None:
            self.proprio_norm = stats.proprio_normalizer()
            self.action_norm = stats.action_normalizer()
        self._episode_of_row = self._col[keys.EPISODE_ID].reshape(-1)
        self._last_idx: torch.Tensor | None = None

    def _draw(self) -> tuple[torch.Tensor, torch.Tensor]:
        idx, mask = super()._draw()
        self._last_idx = idx
        return idx, mask

    def sample(self) -> TensorDict:
        out = super().sample()
        idx, To, H = self._last_idx, self.obs_horizon, self.pred_horizon
        rows = history_rows(idx[:, 0], self._episode_of_row, To)  # (B, To)
        rid = out[keys.ROBOT_ID]
        p_mask, a_mask = self.proprio_dim_mask[rid], self.action_dim_mask[rid]
        chunk_rows = torch.cat([rows[:, : To - 1], idx[:, : H - To + 1]], dim=1)  # (B, H)
        col = self._col
        hist = {
            keys.PROPRIO: self.proprio_norm.normalize(col[keys.PROPRIO][rows], rid)
            * p_mask[:, None, :],
            keys.TCP_POSE: col[keys.TCP_POSE][rows],
            keys.TASK_STATE: col[keys.TASK_STATE][rows],
            keys.TASK_STATE_MASK: col[keys.TASK_STATE_MASK][rows],
            keys.ACTION_CHUNK: self.action_norm.normalize(col[keys.ACTION][chunk_rows], rid)
            * a_mask[:, None, :],
        }
        out[HISTORY] = TensorDict(hist, batch_size=out.batch_size)
        return out


class HistorySource:
    """Random history-window batches over one loaded split: ``sample(B, generator)``, as
    :class:`~motif_rl.data.sources.WindowSource` (whose Stage III windows it extends)."""

    def __init__(
        self,
        dataset: DemoDataset,
        data: DataConfig,
        obs_horizon: int,
        pred_horizon: int,
        stats: NormalizationStats | None = None,
        pair_balance: float = 1.0,
    ):
        self.dataset, self.data, self.stats, self.pair_balance = dataset, data, stats, pair_balance
        self.obs_horizon, self.pred_horizon = obs_horizon, pred_horizon
        self.num_windows = len(dataset) - dataset.num_episodes  # Stage III's: no final rows
        self._samplers: dict[int, HistoryWindows] = {}

    @classmethod
    def from_window_source(
        cls, source, obs_horizon: int, pred_horizon: int, stats: NormalizationStats | None = None
    ) -> HistorySource:
        """The history source over a Stage III ``WindowSource``'s split (its pair balance)."""
        return cls(
            source.dataset, source.data, obs_horizon, pred_horizon, stats, source.pair_balance
        )

    def sample(self, batch_size: int, generator: torch.Generator) -> TensorDictBase:
        sampler = self._samplers.get(batch_size)
        if sampler is None:
            d = self.data
            sampler = self._samplers[batch_size] = HistoryWindows(
                self.dataset,
                batch_size,
                obs_horizon=self.obs_horizon,
                pred_horizon=self.pred_horizon,
                stats=self.stats,
                window=d.window_size,
                action_horizon=d.action_horizon,
                ktc=d.ktc,
                pair_balance=self.pair_balance,
            )
        sampler.buffer.set_rng(generator)
        sampler.generator = generator
        return sampler.sample()
