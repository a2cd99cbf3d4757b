"""A scenario end to end: its certificate, its fit to the hulls, and its simulated run.

Owns :func:`~shoal.mission.design.design` (Theorems 1-2 applied to a scenario, with the
channel's certificate and the hulls' capability check, :mod:`.design_capability`) and the
value it returns (:mod:`.design_result`), its safety block (:mod:`.design_safety`), the fit to the envelope (:mod:`.fit`), the memory
a run needs, counted before it starts (:mod:`.run_memory`), and
:func:`~shoal.mission.simulation.simulate` (design, run, assemble the result Dataset).

It may import every layer below it (certify, channels, vehicles, the engine, scenario); it
is where a certificate runs the engine (the capability check flies the ideal fleet; the safety
block reads the unfiltered fleet's speeds).
Output, reproduction, sweeps and the CLI import it.
"""
