"""formcert's trusted core: certificate types, file format, exact checker. Imports no solver."""

from proofs import claims as _claims  # noqa: F401  (registers the generic claim kinds)
from proofs import formation_claims as _formation_claims  # noqa: F401  (registers the formation kinds)
from proofs import interval as _interval  # noqa: F401  (registers interval_inclusion)
from proofs import reach_claims as _reach_claims  # noqa: F401  (registers nav_reach)
