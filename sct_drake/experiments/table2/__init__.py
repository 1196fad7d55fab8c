"""Table II: the computation-time benchmark (``sct-drake bench``), its tasks, its text, and the
Drake baseline it is timed against."""
