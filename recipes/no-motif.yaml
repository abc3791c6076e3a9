# Baseline "only stage3" (paper Table 1, "w/o motif guidance"): the sim-interleaved-cpu protocol
# with one change, a Stage III policy without motif tokens (same DiT, same context encoders).
# Stage I/II are the MOTIF run's (same inputs, same hash): they are reused when already trained.
base: sim-interleaved-cpu
name: no-motif
policy:
  motif: none
