"""The name lists that every layer checks against, defined once."""

SIMS = ("sim1", "sim2")  # particles; Fossen AUVs with current and sonar noise
REWARD_SETTINGS = ("cooperative", "mixed", "split")

# Why an episode stopped.  The simulator kernel stores the index into
# STATUS_NAMES; "" means still running (or stopped by the caller).
# "numerical_divergence": the integrator produced a non-finite (or absurdly fast)
# AUV state; the kernel keeps the last finite state and ends the episode.  It
# is an error of the configuration, not an outcome: callers report it as one.
STATUS_NAMES = ("", "collision", "target_lost", "time_limit", "numerical_divergence")
TERMINAL_REASONS = ("collision", "target_lost", "numerical_divergence")  # terminated: the next state is absorbing
TRUNCATION_REASONS = ("time_limit",)  # truncated: bootstrap from the next state
TERMINATION_REASONS = TERMINAL_REASONS + TRUNCATION_REASONS + ("",)
