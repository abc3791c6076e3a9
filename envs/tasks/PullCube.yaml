# Pull the cube back into the goal region behind it (upstream PullCube-v1).
task: PullCube
env_id: PullCube-v1
instruction: pull the cube to the goal region
max_episode_steps: 150
entities: [obj, goal_region]
robots:
  widowxai:
    # the goal lies 0.2 m behind the cube, towards the base: shift less
    layout: {center: [-0.15, 0.0], scale: 1.0}
