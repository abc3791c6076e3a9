# Stack the red cube on the green cube and let go (upstream StackCube-v1).
task: StackCube
env_id: StackCube-v1
instruction: stack the red cube on top of the green cube
max_episode_steps: 250
entities: [cubeA, cubeB]
