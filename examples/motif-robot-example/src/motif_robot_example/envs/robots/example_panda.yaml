# The example robot's layout and cameras (same keys as the library's envs/robots/*.yaml).
robot: example_panda
layout: {center: [0.0, 0.0], scale: 1.0}
cameras:
  wrist_camera: {eye: [0.08, 0.0, -0.1], target: [0.0, 0.0, 0.15], mount: tcp}
# Optional: the pushing experts' TCP height above the table (m); absent = derived from the
# fingers' geometry (docs/embodiments.md, "The env specs").
# expert: {push_height: 0.02}
