"""Formation-specific certificates: each controller's domain and goal, Theorems 2.1/2.2 bounds,
prepares relations, switched stability. Built on :mod:`verify.sos` and checked by :mod:`proofs`."""
