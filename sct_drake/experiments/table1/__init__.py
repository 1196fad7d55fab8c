"""Table I, Fig. 8 and Fig. 9: the activation sweeps (``sct-drake sweep``), their trials, trial log,
metrics and figures, and the margin study of the layered verdicts."""
