"""The diagram assembled from the systems, and what a person sees of it: Meshcat visualization,
replays, captions, and the live session's input gate."""
