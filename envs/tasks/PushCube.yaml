# Push the cube into the red/white goal region (upstream PushCube-v1).
task: PushCube
env_id: PushCube-v1
instruction: push the cube to the goal region
max_episode_steps: 150
# Scene actors that the layout relocates and that form the task state (base frame).
entities: [obj, goal_region]
robots:
  widowxai:
    # the goal lies 0.2 m beyond the cube: shift further back
    layout: {center: [-0.3, 0.0], scale: 1.0}
