"""Robustness campaigns (design §7): many scenarios through plant -> sensors -> vehcan's
strategy on Dask, one row of scores and flags per case.

One module per concern:
  spec        the SPEC (TOML) parsed strictly into a frozen model
  sampling    Latin hypercube / grid points of each family
  vocabulary  the scenario families (sim_ecu.scenarios, or the stand-in until it lands)
  keys        case ids and the code version (what --resume trusts)
  case        one case, a pure function run on any worker
  scoring     the scores of `sim-ecu validate` and the per-case flags
  cluster     Dask: LocalCluster or an existing scheduler, map + as_completed, progress
  store       DIR/cases/*.json as results arrive; results.parquet / .csv
  summary     summary.md against the paper's Tables 2-4
  plots       heatmaps, CDFs, the ten worst cases
  bench       throughput with 1 and 2 workers, per-case overhead
  command     the `sim-ecu campaign` subcommand
"""
