"""Expert demonstrations on disk (HDF5)."""
