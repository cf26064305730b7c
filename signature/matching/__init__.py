"""Matching signatures and trajectories: DTW (Eq. 15), its costs and 1-NN search, compare, rigid alignment."""
