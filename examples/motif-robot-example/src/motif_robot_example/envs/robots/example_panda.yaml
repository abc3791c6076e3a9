# The example robot's layout and cameras (same keys as the library's envs/robots/*.yaml).
robot: example_panda
layout: {center: [0.0, 0.0], scale: 1.0}
cameras:
  wrist_camera: {eye: [0.08, 0.0, -0.1], target: [0.0, 0.0, 0.15], mount: tcp}
