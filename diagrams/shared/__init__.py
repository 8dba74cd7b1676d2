"""What both papers' experiments use: scenario I/O, folds, compute (joblib / Dask), figures,
Meshcat playback and the bench's harness. Imports no paper's module."""
