"""Analysis: deterministic rollouts, the gait metrics of Sect. 5, summaries, figures, training
curves and videos."""
