"""Scenario files: read, validated and built into the values the engine runs.

Owns the schema (:mod:`.schema`, one strict pydantic model per section), the section
builders (:mod:`.build`: topology, formation, gains, states, settings), the registries of
vehicle and channel kinds (:mod:`.registry`: a new kind is one line there), and loading with
the packaged scenarios (:mod:`.load`). Nothing a file holds is executed: formulas go through
the formation language's whitelist.

It may import every layer below it (base, graph, formation, certify, channels, vehicles and
the engine's state checks); the mission, output, sweep and CLI layers import it.
"""
