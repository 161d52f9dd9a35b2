"""Experiments built on the library: the paper's figures and tables as reproducible, resumable runs."""
