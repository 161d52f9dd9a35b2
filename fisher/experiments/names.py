"""Names of the experiments of ``fisher reproduce``, importable without torch."""

FIGURES = ("fig6", "fig7")  # stage 1: training curves (fisher.experiments.reproduce)
STAGE2 = ("fig8", "fig9", "table2", "table3", "datasets")  # stage 2 (fisher.experiments.stage2)
EXPERIMENTS = FIGURES + STAGE2
MAX_DAGGER = 5  # table2/table3 --dagger K: the most DAgger iterations
DAGGER_EPISODES, DAGGER_EPISODES_QUICK = 20, 1  # relabelled episodes per model per iteration
