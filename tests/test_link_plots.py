"""The links figure a person reads, and result files whose edges name no agent.

The figure is drawn from a small packet-channel Dataset built here (the variables a TDMA run
writes), so each panel's content can be checked: the channel's description stays inside the
figure, an all-in-range panel says so in words instead of one dark block, and the
packets-lost axis counts in whole packets.
"""

import re
import subprocess
import sys

import matplotlib
import numpy as np
import pytest
import xarray as xr

import shoal
from shoal.errors import ScenarioError
from shoal.output import io
from shoal.output.link_plots import links

matplotlib.use("Agg")


def packet_dataset(in_range: np.ndarray, channel: str) -> xr.Dataset:
    t = np.linspace(0.0, 20.0, in_range.shape[0])
    edges = in_range.shape[1]
    lost = np.minimum(np.arange(t.size)[:, None] // 7, 3) * np.ones((1, edges), dtype=int)
    return xr.Dataset(
        {
            "information_age": (("time", "edge"), np.tile((t % 2.0)[:, None], (1, edges))),
            "packets_lost": (("time", "edge"), lost),
            "packets_received": (
                ("time", "edge"),
                np.arange(t.size)[:, None] * np.ones((1, edges)),
            ),
            "link_in_range": (("time", "edge"), in_range),
            "live_spanning_tree": (("time",), in_range.all(axis=1)),
        },
        coords={
            "time": t,
            "edge_receiver": ("edge", np.arange(edges) % 3 + 1),
            "edge_sender": ("edge", (np.arange(edges) + 1) % 3 + 1),
        },
        attrs={"channel": channel},
    )


LONG_CHANNEL = (
    "tdma: 3 slots of 0.5 s (frame 1.5 s), packets of 64 bytes at 80 bit/s, loss 10 % "
    "independent, range 500 m, sound 1500 m/s, relative information, price $5 $x^2$"
)


def test_the_channel_title_fits_the_figure_and_its_dollars_are_text():
    fig = links(packet_dataset(np.ones((41, 3), dtype=bool), LONG_CHANNEL))
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    title = fig._suptitle
    # every dollar escaped: mathtext would typeset (or fail on) the user's text
    assert title is not None and re.search(r"(?<!\\)\$", title.get_text()) is None
    box = title.get_window_extent(renderer)
    frame = fig.bbox
    # inside the figure on both edges (a one-line title ran 40 % past them)
    assert box.x0 >= frame.x0 - 0.5 and box.x1 <= frame.x1 + 0.5, (box, frame)
    matplotlib.pyplot.close(fig)


def test_links_all_in_range_say_so_and_lost_packets_count_in_whole_numbers():
    fig = links(packet_dataset(np.ones((41, 3), dtype=bool), "tdma"))
    fig.canvas.draw()
    panel = fig.axes[2]
    assert not panel.images  # no solid block
    assert any("all 3 links stay in range" in t.get_text() for t in panel.texts)
    ticks = fig.axes[1].get_yticks()
    assert len(ticks) >= 2 and np.allclose(ticks, np.round(ticks))
    matplotlib.pyplot.close(fig)
    # a link that drops out is drawn as the time-by-edge image
    broken = np.ones((41, 3), dtype=bool)
    broken[10:20, 1] = False
    fig = links(packet_dataset(broken, "tdma"))
    assert len(fig.axes[2].images) == 1 and not fig.axes[2].texts
    matplotlib.pyplot.close(fig)


@pytest.mark.parametrize("value", [-1.0, 0.0, "past the last", 1.5])
def test_a_result_whose_edge_names_no_agent_is_refused(tmp_path, value):
    ds = shoal.simulate(shoal.load_scenario("paper-sim1"))
    ds = ds.isel(time=slice(0, 5))
    value = ds.sizes["agent"] + 1.0 if isinstance(value, str) else value
    shown = f"{value:g}"
    receivers = np.arange(ds.sizes["agent"], dtype=float) + 1
    receivers[2] = value
    ds = ds.assign_coords(
        edge_receiver=("edge", receivers), edge_sender=("edge", np.roll(receivers, 1))
    )
    path = tmp_path / "result.nc"
    ds.to_netcdf(path, engine="h5netcdf")
    with pytest.raises(ScenarioError, match=rf"edge_receiver\[2\] = {shown} names no agent"):
        io.read_result(path)
    proc = subprocess.run(
        [sys.executable, "-m", "shoal.cli", "plot", str(path), "-o", str(tmp_path / "f")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "names no agent" in lines[0], proc.stderr
