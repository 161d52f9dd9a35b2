"""The notebooks run as tests (nbmake) on a smaller grid: the same cells, fewer episodes.

Each notebook reads FISHER_NOTEBOOK_QUICK=1 in its first code cell; the kernel nbmake starts
inherits this process's environment.  Run a notebook by hand (or with the variable unset) for
its whole grid.
"""
import os

os.environ.setdefault("FISHER_NOTEBOOK_QUICK", "1")
