"""Motion classes: GMM cluster signatures (Section 3.2) and 1-NN/GMM classification."""
