"""Recording and reading episodes: rollout, the dataset format and its checked loader."""
