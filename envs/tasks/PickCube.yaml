# Pick up the cube and bring it to the green goal point (upstream PickCube-v1).
task: PickCube
env_id: PickCube-v1
instruction: pick up the cube and move it to the goal
max_episode_steps: 200
entities: [cube, goal_site]
robots:
  widowxai:
    # Upstream already tunes PickCube for the WidowX AI (pick_cube_cfgs.py): use its
    # values, with no further layout change.
    layout: {center: [0.0, 0.0], scale: 1.0}
    attrs:
      cube_half_size: 0.018
      goal_thresh: 0.0225
      cube_spawn_half_size: 0.05
      cube_spawn_center: [-0.25, 0.0]
      max_goal_height: 0.2
      sensor_cam_eye_pos: [0.0, 0.0, 0.35]
      sensor_cam_target_pos: [-0.2, 0.0, 0.1]
      human_cam_eye_pos: [0.45, 0.5, 0.5]
      human_cam_target_pos: [-0.2, 0.0, 0.2]
