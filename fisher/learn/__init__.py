"""Learning from demonstrations: stage 1 (MADAC / MAIDAC) now; see train.py for the loop and policy.py for the results."""
