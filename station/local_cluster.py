"""The LocalCluster `station process ROOT --jobs N` starts (the throughput benchmark
starts the same one, so it measures what the command runs).

One worker process per job, one thread each (the pipeline is numpy-bound; processes, not
threads, use the cores). Dask's nanny pins OpenMP/OpenBLAS/MKL to one thread in each
worker (`distributed.nanny.pre-spawn-environ`), so two workers do not oversubscribe two
cores; the pipeline uses no other thread pool (Open3D is off the processing path, and
OpenCV only decodes frames, single-threaded). The same setting's
MALLOC_TRIM_THRESHOLD_=65536 costs a plain process 40 % more CPU on a session (glibc's
adaptive mmap threshold off), but was measured to cost nothing in a worker, whose tasks
run on a thread of their own (docs/processing-cluster.md): it is left as Dask sets it.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any


@contextmanager
def local_client(jobs: int) -> Iterator[Any]:
    """A distributed.Client on a started LocalCluster of `jobs` worker processes."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=50) as cluster, \
            Client(cluster) as client:
        yield client
