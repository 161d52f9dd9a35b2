"""Learning from demonstrations: stage 1 (MADAC / MAIDAC); train.py holds the loop, policy.py the results."""
