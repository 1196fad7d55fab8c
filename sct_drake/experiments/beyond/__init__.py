"""Experiments beyond the paper's: forearm crossings with re-checks (``sct-drake crossings``) and
the fallback search on refused starts (``sct-drake suggest-bench``)."""
