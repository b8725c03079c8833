"""The LocalCluster `station process ROOT --jobs N` starts, and the environment of its
workers (the throughput benchmark starts the same one).

One worker process per job, one thread each (the pipeline is numpy-bound; processes, not
threads, use the cores). Dask's nanny already pins OpenMP/OpenBLAS/MKL to one thread per
worker (`distributed.nanny.pre-spawn-environ`), so two workers do not oversubscribe two
cores. The same setting also sets glibc's MALLOC_TRIM_THRESHOLD_=65536, which switches
off glibc's adaptive mmap threshold: every array above 128 kB (a 424x512 depth frame is
870 kB) is then a fresh mmap, page-faulted in and unmapped again, and a session costs
30-50 % more CPU than in a plain process (docs/processing-cluster.md). The workers here
keep glibc's default; a worker holds one session at a time, so its memory stays bounded.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

# Unset in the workers' environment (None removes a pre-spawn variable in Dask's config).
WORKER_ENVIRON_UNSET = ("MALLOC_TRIM_THRESHOLD_",)


def worker_config() -> dict[str, Any]:
    """Dask configuration for the workers this module starts."""
    return {f"distributed.nanny.pre-spawn-environ.{name}": None
            for name in WORKER_ENVIRON_UNSET}


@contextmanager
def local_client(jobs: int) -> Iterator[Any]:
    """A distributed.Client on a started LocalCluster of `jobs` worker processes."""
    import dask
    from distributed import Client, LocalCluster

    with dask.config.set(worker_config()), \
            LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                         dashboard_address=None, silence_logs=50) as cluster, \
            Client(cluster) as client:
        yield client
