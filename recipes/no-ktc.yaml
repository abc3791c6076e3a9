# Ablation (paper Table 5, "w/o KTC"): the sim-interleaved-cpu protocol with one change, pose
# windows in the absolute base frame instead of the first-pose frame. Every stage retrains.
base: sim-interleaved-cpu
name: no-ktc
data:
  ktc: false
