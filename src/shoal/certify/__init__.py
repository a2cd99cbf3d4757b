"""Every certificate: what is proven about a design before anything is simulated.

Owns Theorem 1 and Theorem 2 (:mod:`.theory`: K1 by the center's modes, K2 from the Riccati
equation, the stability condition), the formation's feasibility (:mod:`.feasibility`), the
explicit center function (:mod:`.center`), stability over a region (:mod:`.stability_region`),
delay margins and delay spectra (:mod:`.delay_margin`, :mod:`.delay_spectrum`), the TDMA
round's monodromy (:mod:`.tdma_monodromy`, :mod:`.tdma`), the proven age bound
(:mod:`.age_tolerance`), the Monte Carlo loss estimate (:mod:`.loss_estimate`), the gain
search over a channel (:mod:`.gain_search`), the channel section of a certificate
(:mod:`.channel`, :mod:`.edge_delay_channel`, :mod:`.tdma_channel`), the safety barrier and
the formation's clearance (:mod:`.barrier`, :mod:`.clearance`), resilience to losses
(:mod:`.resilience`, :mod:`.event_centre`), switching graphs (:mod:`.switching`,
:mod:`.switching_search`), sampled-data control (:mod:`.sampled`) and what each of them
costs, counted before it runs (:mod:`.cost`).

It may import the base modules, :mod:`shoal.graph`, :mod:`shoal.formation` and the loss and
range models (:mod:`shoal.channels.packet_loss`, plain values), and nothing else: never the
engine, a channel's run path, the vehicles' simulation code, output or the CLI. A channel
hands it plain parameters (:class:`~shoal.certify.links.DelayLinks` and its kin), not itself.
"""
