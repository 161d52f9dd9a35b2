"""Names of the experiments of ``fisher reproduce``, importable without torch."""

FIGURES = ("fig6", "fig7")
