"""Names of the experiments of ``fisher reproduce``, importable without torch."""

FIGURES = ("fig6", "fig7")  # stage 1: training curves (fisher.experiments.reproduce)
STAGE2 = ("fig8", "fig9", "table2", "table3", "datasets")  # stage 2 (fisher.experiments.stage2)
EXPERIMENTS = FIGURES + STAGE2
MAX_DAGGER = 5  # table2/table3 --dagger K: the most DAgger iterations
DAGGER_EPISODES, DAGGER_EPISODES_QUICK = 20, 1  # relabelled episodes per model per iteration
TRAIN_SCENARIOS = ("1", "2", "3", "4", "5")  # stage 2's data (SPEC: scenarios 1-5)
QUICK_TRAIN_SCENARIOS = ("1", "4")  # the quick profile's
# Whose action, through the CBF filter, labels a DAgger iteration's states (not in the paper), and the
# tag its runs and files are named with: the driving model's own, or the APF's field computed on the
# visited state (fisher.experts.apf_feedback: tracking labels as well as safety ones).
DAGGER_LABELLERS = {"self": "", "apf-feedback": "apffb"}
