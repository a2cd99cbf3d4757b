"""The paper reproduced: its simulations, corrected and as printed, at sea, and REPORT.md.

Owns the runs (:mod:`.paper`), the value one reproduced scenario is
(:mod:`.reproduction`), and the report that sets each claim of the paper beside the
reproduced number (:mod:`.report`, :mod:`.sea`). It may import every layer up to
:mod:`shoal.output` and the sweep's value substitution; only the CLI imports it.
"""
