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
