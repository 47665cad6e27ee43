"""Loss-free, resumable sweep output: each finished chunk on disk as it completes.

A sweep with an output path `out` keeps a journal beside it, `<out>.chunks/`: a
`manifest.json` that fingerprints the sweep (the scenario's values and structure, the
variants, the chunk size and solving order, the solver options and surrogate settings)
and one `chunk-NNNNNN.npz` per finished chunk with what the chunk kept (metric table,
result codes, step counts), written to a temporary name and renamed, so a chunk file is
either whole or absent whatever stops the process. When every chunk is in, the labelled
result is written to `out` (`jaxclunk.sweeps.io.save_sweep`, also through a temporary name) and
the journal removed; chunks that failed twice stay missing from the journal (their
variants flagged in `out`), so the journal stays and a resumed run tries them again.

`resume=True` reads the journal back, refuses (ValueError, nothing changed) if its
manifest is not this sweep's, and solves only the missing chunks; on a completed `out`
of this sweep it returns the stored result. Without `resume`, an existing journal is
refused rather than overwritten: it holds finished work.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
from pathlib import Path

import jax
import numpy as np

from .._jax.validation import check_writable

MANIFEST = "manifest.json"


#: Manifest fields, with the words a refusal uses for them.
_FIELDS = {
    "format": "store format",
    "parameters": "varied parameters",
    "grid_shape": "grid shape",
    "variants": "variant values",
    "chunk": "chunk size",
    "order": "solving order (--sort-by; sorted chunks are dealt to the devices, so also --devices)",
    "scenario": "scenario",
    "solver": "solver",
    "options": "solver options",
    "surrogates": "surrogate settings",
}


def journal_path(out) -> Path:
    """The journal directory of output path `out`: `<out>.chunks`."""
    out = Path(out)
    return out.with_name(out.name + ".chunks")


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()[:32]


def _tree_digest(tree) -> str:
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    arrays = [np.asarray(x) for x in leaves]
    return _digest(np.frombuffer(str(treedef).encode(), dtype=np.uint8), *arrays)


def sweep_manifest(base, variants, *, chunk, order, options, surrogates) -> dict:
    """What identifies a sweep's chunks: two runs with equal manifests solve the same
    rows in the same chunks with the same program."""
    from .result import scenario_defaults

    return {
        "format": 2,  # 2: chunks keep the metric table (1 kept the final states)
        "parameters": list(variants.names),
        "grid_shape": None if variants.grid_shape is None else list(variants.grid_shape),
        "variants": _digest(variants.values),
        "chunk": int(chunk),
        "order": _digest(np.asarray(order, dtype=np.int64)),
        "scenario": _tree_digest(base),
        "defaults": scenario_defaults(base),
        "solver": options.solver,
        "options": _tree_digest(options),
        "surrogates": _tree_digest(surrogates),
    }


def _refuse_other(stored: dict, now: dict, where: Path) -> None:
    """ValueError naming what differs between a stored manifest and this sweep's."""
    diffs = []
    for key, words in _FIELDS.items():
        if stored.get(key) != now.get(key):
            if key in ("chunk", "solver", "parameters", "grid_shape"):
                diffs.append(f"{words} ({stored.get(key)} in the store, {now.get(key)} now)")
            else:
                diffs.append(words)
    old, new = stored.get("defaults", {}), now["defaults"]
    changed = [f"{k} {old.get(k)} -> {new.get(k)}" for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
    if changed:
        diffs.append("scenario parameters " + ", ".join(changed))
    if diffs:
        raise ValueError(f"resume: {where} was written by a different sweep ({'; '.join(diffs)}); "
                         "nothing was changed: use another output path or delete it")


class ChunkStore:
    """The journal of one sweep (module docstring). `open` it, read `finished()`,
    `write` chunks as they finish and `finish` with the whole result. `complete` is the
    stored result when a resumed sweep had already finished (nothing to solve)."""

    def __init__(self, out: Path, manifest: dict, complete=None):
        self.out = Path(out)
        self.journal = journal_path(out)
        self.manifest = manifest
        self.complete = complete

    @property
    def attrs(self) -> dict:
        """Attributes the result carries to `out`, so a completed store can be resumed."""
        return {"jaxclunk.manifest": json.dumps(self.manifest, sort_keys=True)}

    @classmethod
    def open(cls, out, base, variants, *, chunk, order, options, surrogates, resume=False) -> "ChunkStore":
        out = check_writable("sweep: out", out)
        journal = journal_path(out)
        manifest = sweep_manifest(base, variants, chunk=chunk, order=order, options=options, surrogates=surrogates)
        if journal.is_dir():
            if not resume:
                raise ValueError(f"sweep: {journal} holds the finished chunks of an interrupted sweep; "
                                 "resume it (--resume) or delete it")
            try:
                stored = json.loads((journal / MANIFEST).read_text())
            except (OSError, ValueError) as exc:
                raise ValueError(f"resume: {journal / MANIFEST} cannot be read ({exc}); nothing was changed") from None
            _refuse_other(stored, manifest, journal)
            return cls(out, manifest)
        if resume:
            if not out.exists():
                raise ValueError(f"resume: nothing to resume at {out} (neither it nor {journal} exists)")
            from .io import load_sweep

            try:
                stored = load_sweep(out)
                stored_manifest = json.loads(stored.attrs["jaxclunk.manifest"])
            except (KeyError, ValueError, OSError) as exc:
                raise ValueError(f"resume: {out} is not a resumable jaxclunk sweep store ({exc}); "
                                 "nothing was changed") from None
            _refuse_other(stored_manifest, manifest, out)
            n_chunks = -(-len(variants) // int(chunk))
            # nothing solved in this run: no timings, every chunk read back
            return cls(out, manifest, complete=dataclasses.replace(
                stored, wall_time=0.0, compile_time=0.0, timings=(), n_resumed=n_chunks))
        journal.mkdir(parents=True)
        _atomic_write(journal / MANIFEST, json.dumps(manifest, indent=1, sort_keys=True).encode())
        return cls(out, manifest)

    def _chunk_file(self, c: int) -> Path:
        return self.journal / f"chunk-{c:06d}.npz"

    def finished(self) -> dict:
        """{chunk index: kept arrays} of the chunks in the journal."""
        done = {}
        for path in sorted(self.journal.glob("chunk-*.npz")):
            with np.load(path) as z:
                done[int(path.stem.split("-")[1])] = [z[f"arr_{i}"] for i in range(len(z.files))]
        return done

    def write(self, c: int, arrays) -> None:
        """Keep chunk `c`'s arrays (atomically: a temporary file renamed)."""
        import io

        buf = io.BytesIO()
        np.savez(buf, *arrays)
        _atomic_write(self._chunk_file(c), buf.getvalue())

    def finish(self, result) -> None:
        """Write the labelled result to `out`; remove the journal unless chunks failed."""
        from .io import is_zarr, save_sweep

        tmp = self.out.with_name(self.out.name + ".tmp")
        zarr = is_zarr(self.out)
        _remove(tmp)
        save_sweep(result, tmp, format="zarr" if zarr else "netcdf")
        _remove(self.out)
        os.replace(tmp, self.out)
        if not result.errors:
            shutil.rmtree(self.journal)


def chunks_kept(out) -> int:
    """How many finished chunks the journal of `out` holds (0 without one)."""
    journal = journal_path(out)
    return len(list(journal.glob("chunk-*.npz"))) if journal.is_dir() else 0


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()
