"""The zarr store of a chaos map: a chunk per block, a checksum per block, readable by xarray.

    ds = chaos_map(P, axes, store="maps/mu_omega.zarr")   # analysis.sweep: writes, resumes
    ds = load_map("maps/mu_omega.zarr")                  # verified read (this module)
    ds = xr.open_zarr("maps/mu_omega.zarr")              # the same Dataset, unverified

Layout (zarr v3 directory)
--------------------------
* one array per coordinate (``mu``, ``omega``, ...: float64, ``units``, ``long_name``);
* one array per measure over the grid (float64, dims named after the axes, NaN where not
  computed) and ``done`` (uint8, 1 where the point's block is computed; ``flag_values``,
  ``flag_meanings``): each chunk is one block of the map ([`BlockGrid`][analysis.map_store.BlockGrid]), compressed with
  zstd and sealed with zarr's crc32c codec (a flipped bit or a truncated chunk fails to decode,
  for any reader);
* ``integrity/checksum`` (uint64, blocks x measures, one chunk per block): for each block and
  measure the 64-bit BLAKE2b digest of the block's values, keyed by the map's fingerprint, the
  block's index and its point range, so a chunk moved to another block, swapped with another or
  copied from another map does not verify. The subgroup is not a variable of the Dataset;
* the group's attributes are the Dataset's: CF-style (``Conventions``, ``title``, ``source``),
  ``dwo_env_version``, ``params_<field>`` for every OscillatorParams field, the schedule, the
  0-1 test and closed-loop settings, and ``fingerprint`` (JSON of everything that defines the
  map, compared on resume). Metadata is consolidated so ``xr.open_zarr`` needs no fallback.

Writing a block: its ``done`` chunk written as 0 (the block is being written), its measure
chunks, then its checksums, then its ``done`` chunk as 1 (each chunk a temporary file renamed
into place by zarr's local store). A block interrupted anywhere before the last write, between
the checksums and ``done`` included, has a ``done`` chunk that reads 0 and counts as not
computed (no warning). ``n_blocks_done``, ``complete`` and ``backend`` in the attributes are
updated when a run ends (a killed run leaves them stale; ``done`` and the checksums are the
truth, and [`load_map`][analysis.map_store.load_map] recounts).

Verification ([`MapStore.verify`][analysis.map_store.MapStore.verify], on every [`load_map`][analysis.map_store.load_map] and every resume): a block is
computed when its checksums are set or its ``done`` chunk reads 1; each of its measure chunks
must then decode and hash to the stored digest, its checksums must all be set and its ``done``
chunk must read 1 (a missing ``done`` chunk beside set checksums is damage, a ``done`` chunk
of zeros an interrupted write). A block failing any of these is *damaged*: [`load_map`][analysis.map_store.load_map]
raises [`StoreDamageError`][analysis.map_store.StoreDamageError] naming the blocks, their grid ranges and the failing measures
(``damaged="mask"`` returns them as not computed, with a warning); a resume warns the same and
recomputes them. Damaged data is never returned as data.

Layout damage ([`MapStore.layout_damage`][analysis.map_store.MapStore.layout_damage]): a deleted or unreadable array (a measure,
``done``, a coordinate, ``integrity/``) makes [`load_map`][analysis.map_store.load_map] raise [`StoreDamageError`][analysis.map_store.StoreDamageError]
naming it; a resume ([`MapStore.repair_layout`][analysis.map_store.MapStore.repair_layout]) recreates it empty, with a warning, so
the blocks it held fail verification and are recomputed, and re-consolidates the metadata: a
resumed store always opens again. A store whose root metadata cannot be read (its group's
``zarr.json``, the fingerprint) is refused with [`StoreDamageError`][analysis.map_store.StoreDamageError] (``overwrite=True``
starts again), since nothing says which map it held.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import warnings

import numpy as np

from dwo_env.params import FIELDS, OscillatorParams

__all__ = ["BlockGrid", "MapStore", "StoreDamageError", "load_map", "params_of", "build_dataset",
           "dataset_attrs", "cf_labelled", "MEASURES", "STORE_VERSION", "COORD_ATTRS", "MEASURE_ATTRS"]

#: Layout version of the store (1: flat arrays without checksums, refused; 2: this layout).
STORE_VERSION = 2
_CHECKSUM = "integrity/checksum"

#: Measures `analysis.sweep.chaos_map` can compute (defined here, the store's layout, and
#: re-exported by `analysis.sweep`), with their one-line definitions (see the module docstring).
MEASURES = {
    "lyapunov": "maximal Lyapunov exponent lambda_1 per unit time (two-trajectory method)",
    "lyapunov_stderr": "batch-means standard error of lambda_1 (10 blocks)",
    "zero_one": "K of the 0-1 test on the stroboscopic series x(kT) (0 regular, 1 chaotic)",
    "well_occupancy": "fraction of stroboscopic samples x(kT) > 0 (right well)",
    "melnikov_ratio": "mu/mu_c with the Melnikov critical amplitude mu_c (NaN where undefined)",
    "x_min": "minimum of x over the averaged periods",
    "x_max": "maximum of x over the averaged periods",
    "u_rms": "RMS control force over the averaged periods (closed loop; 0 open loop)",
}
#: CF-style attributes of the coordinates (the model is nondimensional: units "1").
COORD_ATTRS = {
    "alpha": {"long_name": "damping coefficient alpha", "units": "1"},
    "p": {"long_name": "damping exponent p (damping force alpha sgn(v) |v|^p)", "units": "1"},
    "q": {"long_name": "potential exponent q (restoring force gamma sgn(x) |x|^(q-1))", "units": "1"},
    "delta": {"long_name": "linear stiffness coefficient delta", "units": "1"},
    "gamma": {"long_name": "restoring-force coefficient gamma (nonlinear stiffness)", "units": "1"},
    "mu": {"long_name": "forcing amplitude mu", "units": "1"},
    "omega": {"long_name": "forcing angular frequency omega", "units": "1"},
}
#: CF-style attributes of the measures (time is nondimensional: rates are per unit time).
MEASURE_ATTRS = {
    "lyapunov": {"long_name": "maximal Lyapunov exponent lambda_1", "units": "1"},
    "lyapunov_stderr": {"long_name": "standard error of lambda_1 (batch means)", "units": "1"},
    "zero_one": {"long_name": "0-1 test for chaos K", "units": "1"},
    "well_occupancy": {"long_name": "fraction of stroboscopic samples x(kT) > 0", "units": "1"},
    "melnikov_ratio": {"long_name": "mu / mu_c (Melnikov critical amplitude)", "units": "1"},
    "x_min": {"long_name": "minimum of x over the averaged periods", "units": "1"},
    "x_max": {"long_name": "maximum of x over the averaged periods", "units": "1"},
    "u_rms": {"long_name": "RMS control force over the averaged periods", "units": "1"},
}
DONE_ATTRS = {"long_name": "point's block computed", "units": "1", "flag_values": [0, 1],
              "flag_meanings": "not_computed computed"}


class StoreDamageError(ValueError):
    """A chaos_map store whose blocks fail their checksums (the message names them)."""


# =========================================================================== blocks
class BlockGrid:
    """The map's blocks: chunks of the grid that are contiguous runs of C-order points.

    1-D maps: blocks of ``block_size`` points. 2-D maps of shape ``(n0, n1)``: blocks of
    ``block_size // n1`` whole rows when a row fits (``n1 <= block_size``), otherwise pieces of
    ``block_size`` points of one row. Either way a block is one rectangular zarr chunk and one
    contiguous range ``lo..hi`` of flat indices, and holds at most ``block_size`` points.
    """

    def __init__(self, shape: tuple, block_size: int):
        self.shape = tuple(int(n) for n in shape)
        self.block_size = int(block_size)
        if len(self.shape) == 1:
            self.chunks = (min(self.block_size, self.shape[0]),)
        else:
            n0, n1 = self.shape
            if n1 <= self.block_size:
                self.chunks = (min(n0, self.block_size // n1), n1)
            else:
                self.chunks = (1, self.block_size)
        self.grid = tuple(-(-n // c) for n, c in zip(self.shape, self.chunks))

    @property
    def n_points(self) -> int:
        return int(np.prod(self.shape))

    @property
    def n_blocks(self) -> int:
        return int(np.prod(self.grid))

    def slices(self, b: int) -> tuple:
        """The block's region of the grid (one slice per dim)."""
        idx = np.unravel_index(int(b), self.grid)
        return tuple(slice(i * c, min(n, (i + 1) * c)) for i, c, n in zip(idx, self.chunks,
                                                                          self.shape))

    def range(self, b: int) -> tuple[int, int]:
        """The block's flat C-order point range ``(lo, hi)``."""
        sl = self.slices(b)
        lo = int(np.ravel_multi_index(tuple(s.start for s in sl), self.shape))
        hi = int(np.ravel_multi_index(tuple(s.stop - 1 for s in sl), self.shape)) + 1
        return lo, hi

    def points_done(self, done_blocks: np.ndarray) -> np.ndarray:
        """Per-point uint8 mask (grid shape) from a per-block bool mask."""
        out = np.zeros(self.shape, dtype=np.uint8)
        for b in np.flatnonzero(done_blocks):
            out[self.slices(b)] = 1
        return out


def grid_of(fp: dict) -> BlockGrid:
    return BlockGrid(tuple(len(fp["values"][d]) for d in fp["dims"]), fp["block_size"])


def _describe(fp: dict, grid: BlockGrid, b: int) -> str:
    parts = []
    for d, s in zip(fp["dims"], grid.slices(b)):
        v = fp["values"][d]
        parts.append(f"{d} {v[s.start]:g}" if s.stop - s.start == 1 else
                     f"{d} {v[s.start]:g}..{v[s.stop - 1]:g}")
    key = "c/" + "/".join(str(i) for i in np.unravel_index(int(b), grid.grid))
    return f"block {b} (chunk {key}: {', '.join(parts)})"


def block_digest(fp_canon: str, b: int, lo: int, hi: int, measure: str, values) -> int:
    """64-bit BLAKE2b digest of one block's values of one measure (never 0: 0 means unset)."""
    h = hashlib.blake2b(digest_size=8, key=hashlib.sha256(fp_canon.encode()).digest()[:32])
    h.update(f"{STORE_VERSION}|{b}|{lo}|{hi}|{measure}|".encode())
    h.update(np.ascontiguousarray(values, dtype="<f8").tobytes())
    return int.from_bytes(h.digest(), "little") or 1


def _members(fp: dict) -> dict:
    """``{name: (shape, dtype)}`` of every array of the layout of the map ``fp``."""
    grid = grid_of(fp)
    out = {d: ((len(fp["values"][d]),), "float64") for d in fp["dims"]}
    out.update({m: (grid.shape, "float64") for m in fp["measures"]})
    out["done"] = (grid.shape, "uint8")
    out[_CHECKSUM] = ((grid.n_blocks, len(fp["measures"])), "uint64")
    return out


def _create_member(g, fp: dict, name: str) -> None:
    """Create the array ``name`` of the layout (empty; a coordinate with its values) in group ``g``."""
    from zarr.codecs import Crc32cCodec, ZstdCodec  # lazy: an optional extra, needed only here

    grid = grid_of(fp)
    dims = tuple(fp["dims"])
    comp = (ZstdCodec(), Crc32cCodec())
    if name in dims:
        v = np.asarray(fp["values"][name], dtype=np.float64)
        a = g.create_array(name, shape=v.shape, dtype="float64", dimension_names=(name,),
                           attributes=dict(COORD_ATTRS[name]), compressors=comp, overwrite=True)
        a[:] = v
    elif name in fp["measures"]:
        g.create_array(name, shape=grid.shape, chunks=grid.chunks, dtype="float64",
                       fill_value=np.nan, dimension_names=dims, compressors=comp,
                       attributes=dict(MEASURE_ATTRS[name], description=MEASURES[name]),
                       overwrite=True)
    elif name == "done":
        g.create_array("done", shape=grid.shape, chunks=grid.chunks, dtype="uint8", fill_value=0,
                       dimension_names=dims, compressors=comp, attributes=dict(DONE_ATTRS),
                       overwrite=True)
    elif name == _CHECKSUM:
        try:
            ig = g["integrity"]
        except Exception:  # noqa: BLE001 (missing: KeyError; zarr versions differ)
            ig = g.create_group("integrity", overwrite=True)
        ig.attrs["description"] = ("BLAKE2b-64 digest per block and measure, keyed by the map's "
                                   "fingerprint and the block's index and range; 0: not computed")
        ig.create_array("checksum", shape=(grid.n_blocks, len(fp["measures"])),
                        chunks=(1, len(fp["measures"])), dtype="uint64", fill_value=0,
                        compressors=comp, attributes={"measures": list(fp["measures"])},
                        overwrite=True)
    else:
        raise ValueError(f"{name!r} is not an array of this map's layout")


def _consolidate(path: str) -> None:
    import zarr  # lazy: an optional extra, needed only here

    with warnings.catch_warnings():   # "consolidated metadata is not part of the v3 spec (yet)"
        warnings.filterwarnings("ignore", message="Consolidated metadata", category=UserWarning)
        zarr.consolidate_metadata(path)


def canon(obj) -> str:
    """Canonical JSON (sorted keys) used to compare and key fingerprints."""
    return json.dumps(obj, sort_keys=True)


# =========================================================================== the Dataset
def dataset_attrs(fp: dict, n_blocks_done: int, backend: str | None) -> dict:
    """The netCDF-safe attributes (str, int, float) of a map's Dataset and of its store."""
    dims = tuple(fp["dims"])
    grid = grid_of(fp)
    fixed = [f for f in FIELDS if f not in dims and not (f == "gamma" and fp["gamma_equals_q"]
                                                         and "q" in dims)]
    attrs = {
        "Conventions": "CF-1.8",
        "title": "chaos map of the forced double-well oscillator with fractional damping",
        "source": f"dwo_env {fp['dwo_env_version']}, analysis.sweep.chaos_map",
        "dwo_env_version": fp["dwo_env_version"],
        "chaos_map_store_version": STORE_VERSION,
    }
    attrs.update({f"params_{k}": float(v) for k, v in fp["params"].items()})
    attrs.update({
        "fixed_fields": ",".join(fixed),
        "measures": ",".join(fp["measures"]),
        "x0": fp["x0"], "v0": fp["v0"],
        "transient_periods": fp["transient_periods"], "periods": fp["periods"],
        "steps_per_period": fp["steps_per_period"], "d0": fp["d0"],
        "renorm_every": fp["renorm_every"], "block_size": fp["block_size"],
        "gamma_equals_q": int(fp["gamma_equals_q"]),
        "zero_one_n_c": fp["zero_one"]["n_c"],
        "zero_one_seed": -1 if fp["zero_one"]["seed"] is None else int(fp["zero_one"]["seed"]),
        "zero_one_tol": fp["zero_one"]["tol"],
        "closed_loop": int(fp["policy"] is not None),
        "policy": canon(fp["policy"]) if fp["policy"] is not None else "",
    })
    for k, v in (fp.get("control") or {}).items():
        attrs[f"control_{k}"] = v
    attrs.update({
        "n_blocks": grid.n_blocks, "n_blocks_done": int(n_blocks_done),
        "complete": int(n_blocks_done == grid.n_blocks),
        "well_occupancy_definition": "fraction of stroboscopic samples x(kT) > 0",
        "backend": backend or "",
        "fingerprint": canon(fp),
    })
    return attrs


def cf_labelled(ds):
    """``ds`` (a chaos-map Dataset) with the CF attributes of its variables and of the Dataset
    set: each coordinate's and measure's ``long_name`` and ``units`` (`COORD_ATTRS`,
    `MEASURE_ATTRS`), ``done``'s flags, and ``Conventions``, ``title`` and ``source`` when
    missing. Values are not touched (maps written before these attributes existed get them)."""
    ds = ds.copy()
    for name, attrs in COORD_ATTRS.items():
        if name in ds.variables:
            ds[name].attrs.update(attrs)
    for name, attrs in MEASURE_ATTRS.items():
        if name in ds.variables:
            ds[name].attrs.update(attrs)
    if "done" in ds.variables:
        ds["done"].attrs.update(DONE_ATTRS)
    ds.attrs.setdefault("Conventions", "CF-1.8")
    ds.attrs.setdefault("title", "chaos map of the forced double-well oscillator with fractional damping")
    ds.attrs.setdefault("source", "dwo_env, analysis.sweep.chaos_map")
    return ds


def build_dataset(fp: dict, data: dict, done_blocks: np.ndarray, backend: str | None):
    """The map's Dataset from flat per-measure arrays and the per-block done mask.

    Values of blocks not done are NaN; ``done`` is uint8 (netCDF-safe).
    """
    import xarray as xr  # lazy: an optional extra, needed only here

    dims = tuple(fp["dims"])
    grid = grid_of(fp)
    coords = {d: (d, np.asarray(fp["values"][d], dtype=np.float64), dict(COORD_ATTRS[d]))
              for d in dims}
    done_pts = grid.points_done(done_blocks)
    vars_ = {}
    for m in fp["measures"]:
        vals = np.where(done_pts == 1, np.asarray(data[m], dtype=np.float64).reshape(grid.shape),
                        np.nan)
        vars_[m] = (dims, vals, dict(MEASURE_ATTRS[m], description=MEASURES[m]))
    vars_["done"] = (dims, done_pts, dict(DONE_ATTRS))
    return xr.Dataset(vars_, coords=coords,
                      attrs=dataset_attrs(fp, int(np.sum(done_blocks)), backend))


# =========================================================================== the store
class MapStore:
    """A chaos_map zarr store, opened for writing blocks ([`create`][analysis.map_store.MapStore.create], [`open`][analysis.map_store.MapStore.open])."""

    def __init__(self, path, group, fp: dict):
        self.path = os.fspath(path)
        self.group = group
        self.fp = fp
        self.fp_canon = canon(fp)
        self.grid = grid_of(fp)
        self.measures = tuple(fp["measures"])

    # ------------------------------------------------------------------ create / open
    @classmethod
    def create(cls, path, fp: dict, backend: str | None = None) -> "MapStore":
        """A new store for the map ``fp`` (an existing one at ``path`` is replaced)."""
        import zarr  # lazy: an optional extra, needed only here
        from zarr.codecs import Crc32cCodec, ZstdCodec  # lazy: an optional extra, needed only here

        path = os.fspath(path)
        g = zarr.open_group(store=path, mode="w", zarr_format=3)
        for name in _members(fp):
            _create_member(g, fp, name)
        g.update_attributes(dataset_attrs(fp, 0, backend))   # one metadata write
        _consolidate(path)
        return cls(path, zarr.open_group(store=path, mode="r+"), fp)

    # ------------------------------------------------------------------ layout
    def layout_damage(self) -> dict:
        """``{member: why}`` for the arrays of the layout that are missing or unreadable (read
        from their own metadata on disk, not from the consolidated copy)."""
        import zarr  # lazy: an optional extra, needed only here

        bad = {}
        group_meta = os.path.join(self.path, "integrity", "zarr.json")
        try:
            with open(group_meta, "rb") as f:
                json.loads(f.read())
        except FileNotFoundError:
            bad[_CHECKSUM] = "deleted (its group integrity/)"
        except (OSError, ValueError):
            bad[_CHECKSUM] = "unreadable (the metadata of its group integrity/ does not read)"
        for name, (shape, dtype) in _members(self.fp).items():
            if name in bad:
                continue
            try:
                a = zarr.open_array(store=self.path, path=name, mode="r", zarr_format=3)
            except Exception as exc:  # noqa: BLE001 (missing or a metadata file that does not parse)
                here = os.path.exists(os.path.join(self.path, *name.split("/"), "zarr.json"))
                bad[name] = (f"its metadata does not read ({type(exc).__name__})" if here
                             else "deleted")
                continue
            if tuple(a.shape) != shape or np.dtype(a.dtype) != np.dtype(dtype):
                bad[name] = f"shape {a.shape} / dtype {a.dtype}, the map needs {shape} / {dtype}"
        return bad

    def repair_layout(self, bad: dict) -> None:
        """Recreate the members ``bad`` (from [`layout_damage`][analysis.map_store.MapStore.layout_damage]) empty, re-consolidate the
        metadata and reopen the group (their blocks then fail verification: recomputed)."""
        import zarr  # lazy: an optional extra, needed only here

        if not bad:
            return
        g = zarr.open_group(store=self.path, mode="r+", use_consolidated=False)
        for name in sorted(bad, key=lambda n: n.count("/")):
            target = os.path.join(self.path, *name.split("/"))
            if name == _CHECKSUM and "its group" in bad[name]:
                target = os.path.join(self.path, "integrity")
            if os.path.isdir(target):
                shutil.rmtree(target)
            elif os.path.exists(target):
                os.remove(target)
            _create_member(g, self.fp, name)
        _consolidate(self.path)
        self.group = zarr.open_group(store=self.path, mode="r+")

    @classmethod
    def open(cls, path, mode: str = "r") -> "MapStore":
        """An existing store (``mode`` "r" or "r+"); refuses what is not a chaos_map store
        (``ValueError``) and a store whose root metadata does not read ([`StoreDamageError`][analysis.map_store.StoreDamageError])."""
        import zarr  # lazy: an optional extra, needed only here

        path = os.fspath(path)
        if not os.path.isdir(path):
            raise ValueError(f"store={path!r} is not a zarr group (no such directory)")
        if not os.path.exists(os.path.join(path, "zarr.json")):
            raise StoreDamageError(f"store={path!r}: its root metadata zarr.json is missing, so "
                                   "nothing says which map it holds; recompute it (chaos_map(..., "
                                   "overwrite=True)) or restore the file")
        try:
            g = zarr.open_group(store=path, mode=mode)
            attrs = g.attrs.asdict()
        except Exception as exc:  # noqa: BLE001 (a metadata file that does not parse)
            raise StoreDamageError(f"store={path!r}: its root metadata zarr.json does not read "
                                   f"({type(exc).__name__}: {exc}); recompute it (chaos_map(..., "
                                   "overwrite=True)) or restore the file") from None
        if "fingerprint" not in attrs and "chaos_map" not in attrs:
            raise ValueError(f"store={path!r} is not a chaos_map store")
        version = attrs.get("chaos_map_store_version", 1)
        if version != STORE_VERSION:
            raise ValueError(f"store={path!r} has chaos_map store layout {version}, this version "
                             f"reads layout {STORE_VERSION}: recompute it (overwrite=True)")
        try:
            fp = json.loads(attrs["fingerprint"])
            grid_of(fp)
            _members(fp)
        except Exception as exc:  # noqa: BLE001 (an edited or truncated fingerprint)
            raise StoreDamageError(f"store={path!r}: its fingerprint attribute does not read "
                                   f"({type(exc).__name__}: {exc}); recompute it (chaos_map(..., "
                                   "overwrite=True))") from None
        return cls(path, g, fp)

    # ------------------------------------------------------------------ blocks
    def write_block(self, b: int, res: dict) -> None:
        """Write block ``b``: measure chunks, then checksums, then the done chunk."""
        lo, hi = self.grid.range(b)
        sl = self.grid.slices(b)
        shape = tuple(s.stop - s.start for s in sl)
        done = self._done_writer()
        done[sl] = np.zeros(shape, dtype=np.uint8)   # being written (an explicit chunk of zeros)
        digests = []
        for m in self.measures:
            v = np.asarray(res[m], dtype=np.float64)
            self.group[m][sl] = v.reshape(shape)
            digests.append(block_digest(self.fp_canon, b, lo, hi, m, v))
        self.group[_CHECKSUM][b, :] = np.array(digests, dtype=np.uint64)
        done[sl] = np.ones(shape, dtype=np.uint8)

    def _done_writer(self):
        """The ``done`` array opened so that a chunk of zeros is written (not elided as empty)."""
        import zarr  # lazy: an optional extra, needed only here

        if getattr(self, "_done", None) is None:
            with zarr.config.set({"array.write_empty_chunks": True}):
                self._done = zarr.open_array(store=self.path, path="done", mode="r+", zarr_format=3)
        return self._done

    def _done_chunk_exists(self, b: int) -> bool:
        key = np.unravel_index(int(b), self.grid.grid)
        return os.path.exists(os.path.join(self.path, "done", "c", *(str(int(i)) for i in key)))

    def forget(self, blocks) -> None:
        """Mark ``blocks`` as not computed (before recomputing them)."""
        done = self._done_writer()
        for b in blocks:
            done[self.grid.slices(b)] = 0
            self.group[_CHECKSUM][b, :] = 0

    def _read(self, name: str):
        """``(values, bad)``: the whole array (NaN where unreadable) and its undecodable blocks."""
        arr = self.group[name]
        try:
            return arr[...], set()
        except Exception:  # noqa: BLE001 (a chunk that does not decode): go block by block
            pass
        out = np.full(self.grid.shape, np.nan if name != "done" else 0,
                      dtype=np.float64 if name != "done" else np.uint8)
        bad = set()
        for b in range(self.grid.n_blocks):
            sl = self.grid.slices(b)
            try:
                out[sl] = arr[sl]
            except Exception:  # noqa: BLE001
                bad.add(b)
        return out, bad

    def verify(self):
        """Check every block against its checksums.

        Returns
        -------
        data : dict {measure: (n_points,) float64}
            The values as read (only the blocks in ``done`` are valid).
        done : (n_blocks,) bool
            Blocks computed and verified.
        damaged : dict {block: str}
            Blocks that claim to be computed but fail verification, with the reason.
        """
        nb = self.grid.n_blocks
        try:
            sums = np.asarray(self.group[_CHECKSUM][...], dtype=np.uint64)
            sums_bad = set()
        except Exception:  # noqa: BLE001
            sums = np.zeros((nb, len(self.measures)), dtype=np.uint64)
            sums_bad = set()
            for b in range(nb):
                try:
                    sums[b] = self.group[_CHECKSUM][b, :]
                except Exception:  # noqa: BLE001
                    sums_bad.add(b)
        done_pts, bad_done = self._read("done")
        flagged = np.array([b not in bad_done and bool(np.all(done_pts[self.grid.slices(b)] == 1))
                            for b in range(nb)], dtype=bool)
        claimed = np.any(sums != 0, axis=1) | flagged
        damaged: dict = {b: "its checksums do not decode" for b in sums_bad}
        data = {}
        reasons: dict = {}
        for m in self.measures:
            vals, bad = self._read(m)
            data[m] = vals.reshape(-1)
            for b in bad:
                reasons.setdefault(b, []).append(f"{m} chunk does not decode (truncated or "
                                                 "corrupted)")
        for b in bad_done:
            reasons.setdefault(b, []).append("done chunk does not decode")
        for b in np.flatnonzero(claimed):
            b = int(b)
            if b in sums_bad:
                continue
            lo, hi = self.grid.range(b)
            if not flagged[b] and b not in bad_done and self._done_chunk_exists(b):
                continue  # done chunk of zeros: interrupted after its checksums, not computed
            why = list(reasons.get(b, []))
            if not np.any(sums[b] != 0):
                why.append("its checksums are missing (checksum chunk deleted) though its done "
                           "flag is set")
            else:
                for j, m in enumerate(self.measures):
                    if any(r.startswith(f"{m} ") for r in why):
                        continue
                    if sums[b, j] == 0 or block_digest(self.fp_canon, b, lo, hi, m,
                                                       data[m][lo:hi]) != int(sums[b, j]):
                        why.append(f"{m} checksum mismatch (chunk missing, replaced or moved)")
            if b not in bad_done and not flagged[b]:
                why.append("done flag not set (its done chunk is missing)")
            if why:
                damaged[b] = "; ".join(why)
        done = claimed & flagged
        for b in damaged:
            done[b] = False
        return data, done, damaged

    def describe_damage(self, damaged: dict) -> str:
        return "; ".join(f"{_describe(self.fp, self.grid, b)}: {why}"
                         for b, why in sorted(damaged.items()))

    def finish(self, n_blocks_done: int, backend: str | None) -> None:
        """Update the attributes (counts, backend) and re-consolidate the metadata."""
        self.group.update_attributes(dataset_attrs(self.fp, n_blocks_done, backend))
        _consolidate(self.path)


def load_map(store, *, damaged: str = "raise"):
    """The verified Dataset of a chaos_map zarr store (complete or not).

    Parameters
    ----------
    store : path
        A store written by [`analysis.sweep.chaos_map`][analysis.sweep.chaos_map].
    damaged : {"raise", "mask"}
        What to do with blocks that fail verification: raise [`StoreDamageError`][analysis.map_store.StoreDamageError]
        (default) or return them as not computed (NaN, ``done = 0``) with a RuntimeWarning.

    Returns
    -------
    xarray.Dataset
        As ``chaos_map`` returns it: NaN and ``done = 0`` where not computed.
    """
    if damaged not in ("raise", "mask"):
        raise ValueError(f"damaged={damaged!r}: allowed 'raise' or 'mask'")
    st = MapStore.open(store, mode="r")
    layout = st.layout_damage()
    if layout:
        raise StoreDamageError(
            f"store={st.path!r}: " + "; ".join(f"its array {k!r} is {v}" for k, v in sorted(layout.items()))
            + "; resume with chaos_map(...) and the same settings to repair it (the blocks it held "
            "are recomputed)")
    data, done, bad = st.verify()
    if bad:
        msg = (f"store={st.path!r}: {len(bad)} damaged block(s): {st.describe_damage(bad)}; "
               "resume with chaos_map(...) and the same settings to recompute them")
        if damaged == "raise":
            raise StoreDamageError(msg)
        warnings.warn(msg + "; they are returned as not computed", RuntimeWarning, stacklevel=2)
    backend = st.group.attrs.get("backend") or None
    return build_dataset(st.fp, data, done, backend)


def params_of(ds):
    """The fixed OscillatorParams of a chaos_map Dataset (its ``params_<field>`` attrs)."""
    return OscillatorParams(**{f: float(ds.attrs[f"params_{f}"]) for f in FIELDS})
