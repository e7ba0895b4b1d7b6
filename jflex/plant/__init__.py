"""The plant: the N-link cart-pole with torsional springs, damping and friction (`_plant`), its
linear model at rest (`_linear`) and the Euler–Bernoulli beam lumped into links (`_beam`)."""
