//! Learning synergies: the anechoic mixture model and the PCA / ICA baselines.
