# Lift the peg lying on the table and stand it upright (upstream LiftPegUpright-v1).
task: LiftPegUpright
env_id: LiftPegUpright-v1
instruction: lift the peg and stand it upright
max_episode_steps: 250
entities: [peg]
