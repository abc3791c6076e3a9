# Trossen WidowX AI: base at x=-0.615 like the Panda but a shorter reach (about 0.72 m
# at table height, measured by sampling joint configurations; the Panda reaches 0.88 m).
# Upstream layouts put objects 0.5-0.7 m in front of the base, beyond a top-down grasp.
# Its tasks are shifted towards the base (translation only: object sizes and the
# distances between objects and goals stay exactly as upstream).
robot: widowxai
layout: {center: [-0.25, 0.0], scale: 1.0}
cameras:
  # Its TCP frame approaches along +x.
  wrist_camera: {eye: [-0.1, 0.0, 0.08], target: [0.15, 0.0, 0.0], mount: tcp}
