"""Monte Carlo studies: many seeded simulated identifications, their table and summary.

Modules: ``run_spec`` (:class:`RunSpec`, one run's inputs), ``spec`` (:class:`StudySpec`, the
TOML spec and its expansion into runs), ``run_one`` (one run -> one row), ``table`` (the Parquet
table in parts), ``runner`` (:func:`run_study` on Dask or serially), ``summary`` (distributions
against each factor, the worst runs), ``extras`` (the lazy imports of the ``study`` extra).
Importing this package imports neither dask nor pyarrow.
"""
