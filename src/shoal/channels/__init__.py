"""The channels: what each receiver holds of each sender when the protocol runs.

One module per kind, each holding its options schema, its numpy path, its compiled twin and
the call that builds its certificate's parameters: ideal links (:mod:`.base`, with the
:class:`~shoal.channels.base.Channel` contract every kind fulfils), one constant delay
(:mod:`.delay`, its history in :mod:`.delay_history`), per-edge and propagation delays
(:mod:`.edge_delay`, :mod:`.edge_delay_history`) and time-slotted acoustic links
(:mod:`.tdma`, :mod:`.tdma_options`, :mod:`.tdma_history`) with their loss, range and
quantisation models (:mod:`.packet_loss`).

It may import the base modules, :mod:`shoal.graph` and :mod:`shoal.certify` (to build a
certificate from plain parameters); the engine imports it, never the reverse. The registry
of kinds by name is :mod:`shoal.scenario.registry`.
"""
