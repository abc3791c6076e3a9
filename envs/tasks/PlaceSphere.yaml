# Pick the sphere and place it into the bin (upstream PlaceSphere-v1).
task: PlaceSphere
env_id: PlaceSphere-v1
instruction: place the sphere into the bin
max_episode_steps: 250
entities: [obj, bin]
