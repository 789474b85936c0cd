"""Questions asked of the system beyond the paper's tables: visibility, the egocentric
diagnosis, the learning curve, the ablation, robustness against shifted trial sets and
adaptation to a held-out domain."""
