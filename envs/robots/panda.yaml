# Franka Panda: upstream's tabletop layouts are tuned for it, so the layout is the identity.
robot: panda
layout: {center: [0.0, 0.0], scale: 1.0}
cameras:
  # Wrist camera, mounted on the TCP: behind it and off to the side of the fingers,
  # looking along the approach axis (+z).
  wrist_camera: {eye: [0.08, 0.0, -0.1], target: [0.0, 0.0, 0.15], mount: tcp}
