"""What a user keeps: result files, figures, animations, metrics and the design table.

Owns the output folder and the NetCDF result, written atomically and read back
(:mod:`.io`), the summary JSON, CSV and MATLAB exports (:mod:`.result_files`), every figure
(:mod:`.plots`, :mod:`.force_plots`, :mod:`.link_plots`, :mod:`.graph_plot`, drawn into a
folder by :mod:`.figure_files`, sampled on large fleets by :mod:`.figure_sampling`), the GIF
(:mod:`.animation`), the run's metrics (:mod:`.metrics`, :mod:`.closest_approach`) and the
certificate as a terminal table (:mod:`.design_table`).

It reads results and certificates, so it may import every layer up to :mod:`shoal.mission`;
reproduction, sweeps and the CLI import it.
"""
