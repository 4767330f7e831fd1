"""Everything on disk: every path of a results folder and the cache (:mod:`~harness.store.layout`),
atomic writes and checksummed manifests (:mod:`~harness.store.integrity`), the content-addressed
cache (:mod:`~harness.store.cache`), every cache key and its version (:mod:`~harness.store.keys`)
and point clouds (:mod:`~harness.store.ply`).

Layer 1: imports only the foundation (``errors``, ``userfiles``, ``geometry``, ``metrics``,
``machine``, ``options``).
"""
