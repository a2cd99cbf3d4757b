"""``shoal agent``: one vehicle's certified controller, on a vehicle running DUNE (IMC)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from shoal.cli.common import _EXIT, _fail, _out, app
from shoal.errors import ArgumentError, ShoalError
from shoal.scenario.load import load_scenario

_EPILOG_AGENT = (
    "\b\nExample:\n  shoal agent fleet.toml --vehicle 2 --imc 127.0.0.1:6002 "
    "--origin 41.185,-8.706 --depth 2 --key-file fleet.key\n\n" + _EXIT
)


def _address(text: str, option: str = "--imc") -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ArgumentError(f"{option} {text!r}: expected HOST:PORT")
    return host, int(port)


def _origin(text: str) -> tuple[float, float]:
    try:
        lat, lon = (float(part) for part in text.split(","))
    except ValueError:
        raise ArgumentError(f"--origin {text!r}: expected LAT,LON in degrees") from None
    return lat, lon


@app.command("agent", epilog=_EPILOG_AGENT)
def agent_command(
    scenario: Annotated[str, typer.Argument(help="Scenario file or packaged scenario name.")],
    vehicle: Annotated[int, typer.Option("--vehicle", metavar="K", help="This vehicle, from 1.")],
    imc: Annotated[
        str, typer.Option("--imc", metavar="HOST:PORT", help="The vehicle's DUNE (IMC over UDP).")
    ],
    origin: Annotated[
        str, typer.Option("--origin", metavar="LAT,LON", help="The mission's (0, 0), degrees.")
    ],
    depth: Annotated[float, typer.Option("--depth", metavar="M", help="Depth held (m).")] = 0.0,
    epoch: Annotated[
        float | None,
        typer.Option("--epoch", metavar="UNIX", help="UNIX time of t = 0 (default: now)."),
    ] = None,
    output: Annotated[
        str, typer.Option("--output", metavar="MODE", help="reference or heading-speed.")
    ] = "reference",
    lookahead: Annotated[
        float, typer.Option("--lookahead", metavar="S", help="Seconds to the reference point.")
    ] = 5.0,
    imc_id: Annotated[
        int | None, typer.Option("--imc-id", metavar="N", help="The bridge's IMC address.")
    ] = None,
    key_file: Annotated[
        Path | None, typer.Option("--key-file", metavar="PATH", help="The fleet's key.")
    ] = None,
    peer: Annotated[
        list[str] | None,
        typer.Option(
            "--peer", metavar="HOST:PORT", help="Frames over UDP to this vehicle (repeatable)."
        ),
    ] = None,
    frames_port: Annotated[
        int | None,
        typer.Option(
            "--frames-port", metavar="PORT", min=1, max=65535, help="Hear frames over UDP here."
        ),
    ] = None,
    duration: Annotated[
        float | None,
        typer.Option(
            "--duration", metavar="S", help="Stop at this mission time (default: the run's)."
        ),
    ] = None,
) -> None:
    """Run vehicle K's controller against its DUNE: EstimatedState in, Reference out.

    Frames go out and come in through the vehicle's acoustic modem (IMC UamTxFrame and
    UamRxFrame), or over plain UDP with ``--peer`` and ``--frames-port``. Runs against the
    wall clock until the mission time ``--duration``.
    """
    try:
        from shoal.runtime.agent import Agent

        try:
            from shoal.runtime.imc_bridge import ImcBridge, ImcSettings
        except ImportError:
            raise ArgumentError(
                "--imc needs the IMC library imcpy: pip install 'shoal[imc]'"
            ) from None

        sc = load_scenario(scenario)
        key = None
        if key_file is not None:
            try:
                key = key_file.read_bytes().strip()
            except OSError as exc:
                raise ArgumentError(f"--key-file {key_file}: {exc.strerror}") from None
        settings = ImcSettings(
            _origin(origin),
            time.time() if epoch is None else epoch,
            depth,
            output,
            lookahead,
            0x4000 + vehicle if imc_id is None else imc_id,
        )
        peers = tuple(_address(text, "--peer") for text in peer or [])
        bridge = ImcBridge(Agent(sc, vehicle, key=key), _address(imc), settings, peers, frames_port)
        end = sc.simulation.duration if duration is None else duration
        bridge.run(end)
    except ShoalError as exc:
        raise _fail(exc) from None
    sent = ", ".join(f"{count} {name}" for name, count in sorted(bridge.sent.items()))
    _out.print(
        f"vehicle {vehicle}: ran to t = {end:g} s; sent {sent}; heard {len(bridge.heard)} "
        f"frames, refused {bridge.agent.guard.rejected + bridge.agent.ignored}; "
        f"{bridge.skipped} ticks late",
        highlight=False,
    )
