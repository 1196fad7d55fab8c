"""Experiments of the paper's sec. VI (``sct-drake bench``, ``sct-drake sweep``)."""
