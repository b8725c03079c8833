"""The LocalCluster `station process ROOT --jobs N` starts (the throughput benchmark
starts the same one, so it measures what the command runs).

One worker process per job, one thread each (the pipeline is numpy-bound; processes, not
threads, use the cores). Dask's nanny pins OpenMP/OpenBLAS/MKL to one thread in each
worker (`distributed.nanny.pre-spawn-environ`), so two workers do not oversubscribe two
cores; the pipeline uses no other thread pool (Open3D is off the processing path, and
OpenCV only decodes frames, single-threaded).

The same setting also gives each worker glibc's MALLOC_TRIM_THRESHOLD_=65536 (to hand
freed memory back to the system at once). Setting it turns off glibc's adaptive mmap
threshold, so every numpy array over 128 KiB is mapped and unmapped afresh, its pages
faulted in and zeroed each time: on a one-worker LocalCluster, interleaved on this
machine (2026-12-24, 12 sessions), 1.32 and 1.62 s of worker CPU a session with it,
0.90 and 1.12 s without (docs/processing-cluster.md). The cluster started here unsets
it (`None` in the config removes a variable, as distributed.nanny documents); the
one-thread settings stay.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

WORKER_ENVIRON = "distributed.nanny.pre-spawn-environ"  # set before a worker starts
MALLOC_TRIM = "MALLOC_TRIM_THRESHOLD_"


@contextmanager
def local_client(jobs: int) -> Iterator[Any]:
    """A distributed.Client on a started LocalCluster of `jobs` worker processes."""
    import dask
    from distributed import Client, LocalCluster

    with dask.config.set({WORKER_ENVIRON + "." + MALLOC_TRIM: None}), \
            LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                         dashboard_address=None, silence_logs=50) as cluster, \
            Client(cluster) as client:
        yield client
