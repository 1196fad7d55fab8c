"""The simulated-user study (``sct-drake study``): its trials and its statistics."""
