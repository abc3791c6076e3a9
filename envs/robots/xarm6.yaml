# UFactory xArm6 with a Robotiq gripper; its base sits at x=-0.522, upstream layouts suit it.
robot: xarm6
layout: {center: [0.0, 0.0], scale: 1.0}
cameras:
  wrist_camera: {eye: [0.08, 0.0, -0.1], target: [0.0, 0.0, 0.15], mount: tcp}
