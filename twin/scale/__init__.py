"""Run many seeded jobs on the local process pool or on a Ray cluster, with the same results.

A job is one seeded unit of work (a bench trial, a dataset pile, a tangle pile): a module-level
function and its argument. :func:`twin.scale.engine.run_jobs` runs a list of them on the
engine chosen by ``EngineConfig`` and hands each finished job to a callback in the driver
process, as it finishes; the caller orders the results by job index, so what it writes does not
depend on the engine, the worker count or the completion order. ``twin.scale.journal`` keeps
finished results on disk so that an interrupted run resumes.
"""
