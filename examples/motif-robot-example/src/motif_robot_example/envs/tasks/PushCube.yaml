# Per-task override, layered on top of the library's envs/tasks/PushCube.yaml: only this robot's
# entry, nothing else of the task is repeated.
robots:
  example_panda:
    layout: {center: [-0.02, 0.0], scale: 0.95}
