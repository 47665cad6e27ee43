"""Batched studies: designs of experiments (`Variants`), the result type, lanes and chunks of
the compiled batch, the engine (`sweep`), Dask workers, the resumable chunk store and the
NetCDF/Zarr I/O.
"""

from .variants import Variants as Variants
from .result import SweepResult as SweepResult, ChunkTiming as ChunkTiming, CHUNK_FAILED as CHUNK_FAILED
from .ensemble import Ensemble as Ensemble, jittered_variants as jittered_variants
from .statistics import CellStatistics as CellStatistics
from .engine import sweep as sweep
from .distributed import cluster as cluster
from .store import ChunkStore as ChunkStore, chunks_kept as chunks_kept, journal_path as journal_path
from .io import to_xarray as to_xarray, from_xarray as from_xarray, save_sweep as save_sweep, load_sweep as load_sweep
