"""Experiments, by what they reproduce: ``table1/`` (the activation sweeps: Table I, Figs. 8 and
9), ``table2/`` (the computation-time benchmark and its Drake baseline), ``study/`` (simulated
users), ``beyond/`` (crossings, the fallback search); beside them what they share: the trial
runner (local processes or Dask), a sweep's output directory, and small statistics."""
