"""The TensorDict key contract: every key motif-rl reads or writes, in one place.

Shapes are per environment / per sample; a leading batch dim ``B`` (and a time dim ``T``
in trajectories) comes first. ``J`` = robot joints, ``A`` = robot action dim,
``E`` = MAX_TASK_ENTITIES. See docs/keys.md.
"""

# Observations (env output, also stored per step in demonstrations)
PROPRIO = "proprio"  # (2J,) float: [qpos, qvel] of the robot, embodiment-specific
TCP_POSE = "tcp_pose"  # (7,) float: TCP [x, y, z, qw, qx, qy, qz] in the robot base frame
TASK_STATE = "task_state"  # (E, 7) float: object/goal poses in the robot base frame
TASK_STATE_MASK = "task_state_mask"  # (E,) bool: which rows of TASK_STATE are real entities
RGB_BASE = "rgb_base"  # (H, W, 3) uint8: third-person camera
RGB_WRIST = "rgb_wrist"  # (H, W, 3) uint8: wrist camera
ROBOT_ID = "robot_id"  # () int64: index into the embodiment registry
TASK_ID = "task_id"  # () int64: index into the task list
INSTRUCTION_ID = "instruction_id"  # () int64: index of the language instruction
EPISODE_SEED = "episode_seed"  # () int64: ManiSkill episode seed of the current episode

# Task outcome (env output)
SUCCESS = "success"  # (1,) bool: task solved at this step
SUCCESS_ONCE = "success_once"  # (1,) bool: solved at any step so far in this episode

# TorchRL's standard keys, named here so code reads the same everywhere
ACTION = "action"  # (A,) float: target joint positions + gripper command
REWARD = "reward"  # (1,) float
DONE = "done"  # (1,) bool
TERMINATED = "terminated"  # (1,) bool
TRUNCATED = "truncated"  # (1,) bool
IS_INIT = "is_init"  # (1,) bool: first step of an episode (torchrl's InitTracker)

# Trajectory-only keys (demonstrations)
PROGRESS = "progress"  # () float: normalised time t / T within the demonstration
EPISODE_ID = "episode_id"  # () int64: episode index inside its dataset

# Training samples (motif_rl.data builds them; Stage I/II/III read them)
# (H_s, 9) float: KTC-canonical TCP window [pos / scale (3), rot6d (6)]; (H_s, 10) with
# tokenizer.model.gripper_channel: + gripper state in [-1, 1] (+1 open)
POSE_WINDOW = "pose_window"
WINDOW_PROGRESS = "window_progress"  # (H_s,) float: progress t/T of each window step
WINDOW_MASK = (
    "window_mask"  # (H_s,) bool: True for real steps, False for padding past the episode end
)
ACTION_CHUNK = (
    "action_chunk"  # (H_a, A_max) float: next H_a actions (normalised), zero-padded to A_max
)
ACTION_CHUNK_MASK = "action_chunk_mask"  # (H_a,) bool: True for real steps of the chunk
ACTION_DIM_MASK = "action_dim_mask"  # (A_max,) bool: which action dims this robot has
PROPRIO_DIM_MASK = "proprio_dim_mask"  # (P_max,) bool: which proprio dims this robot has

# Stage I tokenizer outputs (motif_rl.tokenizer writes them; Stages II/III read them)
# (M, d_e) float: encoder tokens z_e of a pose window (Stage II regresses onto these)
MOTIF_Z_E = "motif_z_e"
MOTIF_Z_Q = "motif_z_q"  # (M, d_e) float: quantised tokens z_q (the chosen codebook vectors)
MOTIF_CODES = "motif_codes"  # (M,) int64: codebook index of each token
POSE_WINDOW_RECON = (
    "pose_window_recon"  # (H_s, 9|10) float: decoder reconstruction of POSE_WINDOW (same layout)
)
EMBODIMENT_LOGITS = (
    "embodiment_logits"  # (M, R) float: embodiment discriminator logits per token (R robots)
)

# Stage II context and prediction (motif_rl.predictor); Stage III cross-attends to the context
CONTEXT_TOKENS = "context_tokens"  # (N_c, D_c) float: frozen observation + language tokens
CONTEXT_MASK = "context_mask"  # (N_c,) bool: True for real context tokens
# (N_p, D_c) float: what the policy cross-attends to (policy.model.context: Stage II tokens,
# its own task-state tokens, or both)
POLICY_CONTEXT_TOKENS = "policy_context_tokens"
POLICY_CONTEXT_MASK = "policy_context_mask"  # (N_p,) bool
MOTIF_PRED = "motif_pred"  # (M, d_e) float: predicted continuous motif tokens (z-hat)

# Stage III actor (motif_rl.policy): rollout-time entries
# (P_max,) float: PROPRIO normalised per robot and zero-padded (the policy's input at rollout)
POLICY_PROPRIO = "policy_proprio"
# (H_a, A) float: current action chunk in the env's action space (de-normalised)
POLICY_ACTION_CHUNK = "policy_action_chunk"

# Residual RL (motif_rl.rl): the combined actor keeps the frozen base actor's proposal
# (A,) float: the base actor's action before the residual correction (env action space)
BASE_ACTION = "base_action"
# (H_a, A_max) float: the initial noise of the next chunk's flow sampling, chosen by a noise-space
# policy (motif_rl.residual.noise) instead of drawn (policy.actor.chunk_noise: steered)
STEERED_NOISE = "steered_noise"
