"""Read a saved result back and draw from it: the figures shoal draws, and one of your own.

Simulates the packaged paper-sim1 into a folder (as `shoal simulate` would), then works only
from result.nc. Run: python examples/plot_saved_result.py [OUTPUT_DIR]
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import shoal
from shoal.output.io import write_netcdf

out = Path(sys.argv[1] if len(sys.argv) > 1 else "example-output") / "plot_saved_result"
out.mkdir(parents=True, exist_ok=True)
write_netcdf(shoal.simulate(shoal.load_scenario("paper-sim1")), out / "result.nc")

ds = shoal.read_result(out / "result.nc")  # an xarray.Dataset, with units on every variable
shoal.save_figures(ds, out / "figures")

fig, ax = plt.subplots(figsize=(6, 4))
t = ds["time"].values
for agent in ds["agent"].values:
    east = ds["position"].sel(agent=agent, axis=ds["axis"].values[1])
    ax.plot(t, east, label=f"agent {agent}")
ax.set_xlabel("time (s)")
ax.set_ylabel(f"east ({ds['position'].attrs.get('units', 'm')})")
ax.set_title("paper-sim1: each vehicle's east position")
ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
fig.tight_layout()
fig.savefig(out / "east.png", dpi=100)
print(f"figures in {out / 'figures'}, and {out / 'east.png'}")
