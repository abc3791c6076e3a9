# Upper bound: the sim-interleaved-cpu protocol with one change, Stage III conditioned on
# ground-truth motifs (Stage I encoder + codebook on the future pose window) instead of the
# Stage II prediction. Stage I/II are the MOTIF run's. Evaluation uses an oracle: at each episode
# start the pair's expert is run for the same seed in a private env, and every re-plan encodes
# the expert's reference window from the current step (motif_rl/policy/oracle.py).
base: sim-interleaved-cpu
name: gt-motif
policy:
  motif: ground_truth
