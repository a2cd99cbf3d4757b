"""``shoal list``: what shoal ships, read from its registries."""

from __future__ import annotations

from shoal.cli.common import _EPILOG_LIST, _out, app
from shoal.text import for_terminal


@app.command("list", epilog=_EPILOG_LIST)
def list_command() -> None:
    """List what shoal ships: scenarios, hulls, torpedoes, shapes, topologies, channels."""
    from shoal.formation.shapes import SHAPES
    from shoal.scenario.load import packaged_names, packaged_text, read_toml
    from shoal.scenario.registry import CHANNELS, VEHICLES
    from shoal.scenario.schema import TOPOLOGY_KINDS
    from shoal.vehicles.hulls import HULLS
    from shoal.vehicles.torpedo_sets import TORPEDOES

    lines = ["scenarios (shoal design NAME, shoal simulate NAME -o DIR):"]
    for name in packaged_names():
        about = read_toml(packaged_text(name), name).get("description", "")
        lines.append(f"  {name:<24} {about}")
    lines.append(f"vehicle models ([vehicle] model): {', '.join(VEHICLES)}")
    lines.append("hulls (model = 'auv3dof', parameters):")
    lines += [f"  {name:<24} {HULLS[name]().source}" for name in HULLS]
    lines.append("torpedoes (model = 'torpedo', parameters):")
    lines += [f"  {name:<24} {t.sources[0]}" for name, t in TORPEDOES.items()]
    lines.append(f"formation shapes ([formation] shape): {', '.join(SHAPES)}")
    kinds = ", ".join(f"{name} ({about})" for name, about in TOPOLOGY_KINDS.items())
    lines.append(f"topologies ([topology] kind): {kinds}")
    lines.append(f"channels ([channel] kind): {', '.join(CHANNELS)}")
    for line in lines:
        _out.print(for_terminal(line), highlight=False, soft_wrap=True)
