"""validate: nonlinear closed-loop simulation, metrics and reports (built by later issues)."""
