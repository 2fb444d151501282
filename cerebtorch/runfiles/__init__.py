"""What a run directory holds and how it is read back: trials.csv's columns and writer, the
resolved config, snapshots and TensorBoard scalars, and :class:`RunFileError` for a file that
cannot be read. Below training and analysis, which both use it; it imports neither."""
