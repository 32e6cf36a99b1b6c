"""The paper's tracker: acquisition (section 3), the articulated model and its EKF (section 4),
Mahalanobis labelling and the multilevel model (section 6)."""
