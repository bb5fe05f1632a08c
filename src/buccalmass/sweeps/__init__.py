"""Sweeps and global sensitivity at scale: specs, the Zarr store, execution on Dask.

* :mod:`.spec`: the TOML sweep specification, checked before any work, and its design;
* :mod:`.store`: the Zarr store (an xarray Dataset over ``member``), its skeleton and resume;
* :mod:`.run`: chunks of members through :func:`buccalmass.solve.simulate`, on a Dask cluster;
* :mod:`.cluster`: that cluster (a LocalCluster forked from a preloaded fork server, or yours);
* :mod:`.sensitivity`: Sobol' and Morris indices with SALib, through the same machinery.
"""
