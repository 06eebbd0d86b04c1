# Reversed-time Van der Pol oscillator: the origin is stable, its region of attraction is bounded by
# the (unstable) limit cycle. V defaults to x^T P x with A^T P + P A = -I for the linearisation.
name: vanderpol
state: [x1, x2]
dynamics:
  - "-x2"
  - "x1 + (x1^2 - 1)*x2"
