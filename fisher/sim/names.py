"""The name lists that every layer checks against, defined once."""

SIMS = ("sim1", "sim2")  # particles; Fossen AUVs with current and sonar noise
REWARD_SETTINGS = ("cooperative", "mixed", "split")

# Why an episode stopped.  The simulator kernel stores the index into
# STATUS_NAMES; "" means still running (or stopped by the caller).
STATUS_NAMES = ("", "collision", "target_lost", "time_limit")
TERMINAL_REASONS = ("collision", "target_lost")  # terminated: the next state is absorbing
TRUNCATION_REASONS = ("time_limit",)  # truncated: bootstrap from the next state
TERMINATION_REASONS = TERMINAL_REASONS + TRUNCATION_REASONS + ("",)
